import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def model():
    from mjdetumble.params import load_model

    return load_model()


@pytest.fixture(scope="session")
def case1():
    from mjdetumble.cases import load_case

    return load_case(1)


@pytest.fixture(scope="session")
def case2():
    from mjdetumble.cases import load_case

    return load_case(2)


@pytest.fixture(scope="session")
def state1(model, case1):
    from mjdetumble.initial import initial_state

    return initial_state(model, case1)
