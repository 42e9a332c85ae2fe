"""The learning curve: training return and MuJoCo evaluation return against env steps, with the baselines as lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjdetumble.util.atomic import atomic_write_bytes


def learning_curve(res: dict, path: Path, *, title: str | None = None) -> Path:
    """Draw ``res`` (a train.json result) into a PNG at path (written atomically)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.2), dpi=110)
    tr = np.array(res["curve"]["train"], float).reshape(-1, 4)
    evr = np.array(res["curve"]["eval"], float).reshape(-1, 4)
    if tr.size:
        pen = res.get("config", {}).get("train_penalty")
        what = f" (shaped: penalty {pen:g})" if pen is not None and res["curve"].get("train_return") != "env" else ""
        ax.plot(tr[:, 0], tr[:, 1], color="tab:blue", lw=1, label=f"training return{what} (batched analytic env)")
    if evr.size:
        cfg = res.get("config", {})
        ax.errorbar(evr[:, 0], evr[:, 1], yerr=evr[:, 2], color="tab:orange", marker="o", ms=4, capsize=2,
                    label=f"MuJoCo evaluation ({cfg.get('eval_integrator', 'fast')}, {cfg.get('eval_episodes', '?')} episodes)")
    steps = res.get("env_steps") or (tr[-1, 0] if tr.size else 1)
    ax.errorbar([steps], [res["eval_return"]], yerr=[res["eval_return_std"]], color="tab:red", marker="*", ms=11,
                capsize=3, ls="none", label=f"final MuJoCo evaluation (default integrator): {res['eval_return']:+.3f}")
    for key, color, name in (("reference_return", "tab:green", "reference"), ("zero_return", "0.3", "zero action"),
                             ("random_return", "0.6", "random actions")):
        ax.axhline(res[key], color=color, ls="--", lw=1, label=f"{name}: {res[key]:+.3f}")
    if tr.size:
        ax2 = ax.twinx()
        ax2.plot(tr[:, 0], tr[:, 2], color="tab:purple", lw=0.8, alpha=0.6)
        ax2.set_ylabel("training episode length, steps (purple)", color="tab:purple", fontsize=8)
        ax2.set_ylim(0, max(600.0, float(tr[:, 2].max())))
        ax2.tick_params(axis="y", labelsize=7, colors="tab:purple")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(title or _title(res), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def _title(res: dict) -> str:
    c = res.get("config", {})
    head = f"{res['algo'].upper()}, {res['mode']} mode, {res['env_options']['case']}"
    head += f", {100 * res['inertia_error']:g}% inertia error" if res.get("inertia_error") else ""
    knobs = [f"net {'x'.join(map(str, c['net']))}" if "net" in c else "",
             f"log std {c['log_std_init']:g}" if "log_std_init" in c else "",
             f"reward x{c['reward_scale']:g}" if "reward_scale" in c else "",
             f"train penalty {c['train_penalty']:g}" if c.get("train_penalty") is not None else "",
             f"gamma {c['gamma']:g}" if "gamma" in c else ""]
    return head + "\n" + ", ".join(k for k in knobs if k)


__all__ = ["learning_curve"]
