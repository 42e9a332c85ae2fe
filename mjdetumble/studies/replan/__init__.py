"""Closed-loop detumbling under unknown inertia (issue 19): identify from the motion, re-plan, switch (docs/replanning.md).

Modules: ``options`` (``ReplanOptions``), ``loop`` (``closed_loop``: the MuJoCo plant with the
computed-torque tracker, identification and re-plans), ``trial`` (one perturbed plant of the
robustness study, its record), ``sweep`` (every trial of every level, the robustness JSON format),
``figures``.
"""
