"""Shipping a trained agent: a training run folder's selected policy, its resumable checkpoint and its
record, copied into ``asnmpc/agents/<name>/``, where ``eval`` finds it and ``train --resume`` goes on."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError
from asnmpc.rl.policy import LAYOUT

AGENTS_DIR = Path(__file__).resolve().parent.parent / "agents"
# What a shipped agent holds besides policy.zip (the run's best.zip, else its final policy), each if present.
AGENT_MARK = "agent.json"  # in a shipped agent's folder: its policy.zip is the best evaluation's, not the final
RECORD = ("config.yaml", "overrides.yaml", "meta.json", "train.json", LAYOUT, "eval.csv", "eval.json", "monitor.monitor.csv",
          "learning_curve.png", "checkpoints/last.zip", "checkpoints/state.json")


def shipped_policy(name: str) -> Path:
    """The policy file of the shipped agent ``name`` (``asnmpc/agents/<name>/policy.zip``)."""
    return AGENTS_DIR / name / "policy.zip"


def policy_files(folder: Path) -> tuple[str, str]:
    """(best, final) policy file names of a training folder: ``best.zip`` and ``policy.zip`` in a run
    folder, ``policy.zip`` (what ``eval`` loads) and ``final.zip`` in a shipped agent's folder."""
    return ("policy.zip", "final.zip") if (Path(folder) / AGENT_MARK).is_file() else ("best.zip", "policy.zip")


def ship(run: Path, name: str, agents_dir: Path = AGENTS_DIR) -> Path:
    """Copy the training run ``run`` into ``agents_dir/name`` (replacing what was there); returns the folder.

    ``policy.zip`` is the run's ``best.zip`` (the multi-seed evaluation's choice) when it has one. The
    checkpoint and ``config.yaml`` make the folder a training run itself: ``train --resume`` continues it,
    keeping ``policy.zip`` the best evaluation's policy and writing the final one as ``final.zip`` (``AGENT_MARK``).
    """
    run = Path(run)
    for need in ("config.yaml", "train.json", LAYOUT, "checkpoints/last.zip"):
        if not (run / need).is_file():
            raise UserError(f"{run}: not a training run folder to ship (no {need})")
    if not name or not name.replace("_", "").replace("-", "").isalnum():
        raise UserError(f"agent name '{name}': use letters, digits, '-' and '_' only")
    policy = run / "best.zip" if (run / "best.zip").is_file() else run / "policy.zip"
    if not policy.is_file():
        raise UserError(f"{run}: no best.zip or policy.zip to ship")
    dest = Path(agents_dir) / name
    tmp = dest.parent / f".{name}.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "checkpoints").mkdir(parents=True)
    shutil.copy2(policy, tmp / "policy.zip")
    for rel in RECORD:
        if (run / rel).is_file():
            shutil.copy2(run / rel, tmp / rel)
    for old in (run / "logs").glob("progress*.csv"):
        shutil.copy2(old, tmp / old.name)
    write_text_atomic(tmp / AGENT_MARK, json.dumps({"shipped_from": str(run), "policy": policy.name}))
    if (dest / "README.md").is_file():
        shutil.copy2(dest / "README.md", tmp / "README.md")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    return dest
