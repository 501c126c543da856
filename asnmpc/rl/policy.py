"""Saved policies: the SB3 model file beside a layout file; loading checks the layout first."""

from __future__ import annotations

import json
from pathlib import Path

from asnmpc.atomic import write_text_atomic
from asnmpc.errors import UserError, read_json

LAYOUT = "layout.json"


def write_layout(folder: Path, layout: dict) -> None:
    write_text_atomic(Path(folder) / LAYOUT, json.dumps(layout, indent=2))


def read_layout(layout_file: Path) -> dict:
    """A ``layout.json``, checked: a ``UserError`` naming the file when it is damaged or not a policy's layout."""
    layout = read_json(layout_file, "action")
    if not isinstance(layout["action"], dict) or not isinstance(layout.get("observation"), list):
        raise UserError(f"{layout_file}: not a policy layout (expected 'action' and 'observation' as asnmpc train writes them)")
    return layout


def load_model(path: Path, what: str, **kwargs):
    """SB3's PPO model in the zip ``path`` (``what``: a policy or a checkpoint, for the error): a ``UserError`` when
    the file is not one (truncated, not a zip, another algorithm's)."""
    import zipfile

    from stable_baselines3 import PPO

    try:
        return PPO.load(str(path), device="cpu", **kwargs)
    except (zipfile.BadZipFile, ValueError, KeyError, EOFError, RuntimeError, TypeError, AttributeError, AssertionError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise UserError(f"{what} {path}: not a readable PPO model ({first})") from None


def check_layout(policy_file: Path, expected: dict, appended: bool = False) -> None:
    """A clear error when ``policy_file`` is missing or was trained on another observation/action layout.
    With ``appended``, ``expected`` may add observation fields after the policy's and the choice of the estimate
    (``choose_estimate``) after its action (``widened_params``)."""
    policy_file = Path(policy_file)
    if not policy_file.is_file():
        raise UserError(f"policy file {policy_file}: not found")
    layout_file = policy_file.parent / LAYOUT
    if not layout_file.is_file():
        raise UserError(f"policy {policy_file}: no {LAYOUT} beside it (expected the layout the policy was trained with)")
    got = read_layout(layout_file)
    if appended and isinstance(got.get("observation"), list) and got["observation"] == expected["observation"][:len(got["observation"])]:
        got = {**got, "observation": expected["observation"]}
    action = expected.get("action") or {}
    if appended and action.get("choose_estimate") and got.get("action") == {**{k: v for k, v in action.items() if k != "choose_estimate"},
                                                                          "nvec": action["nvec"][:-1]}:
        got = {**got, "action": action}
    for key in ("action", "observation", "n_p", "ref_stride"):
        if got.get(key) != expected.get(key):
            if key == "observation":
                detail = f"{len(got.get(key) or [])} observation fields, the environment has {len(expected[key])}"
                if len(got.get(key) or []) == len(expected[key]):
                    detail = "the observation fields differ"
            else:
                detail = f"{got.get(key)} != {expected.get(key)}"
            raise UserError(f"policy {policy_file}: layout mismatch in '{key}' ({detail})")


def load_policy(policy_file: Path, expected_layout: dict, appended: bool = False):
    """The PPO model in ``policy_file`` after checking its layout (no environment attached); ``appended`` as
    for ``check_layout``."""
    check_layout(policy_file, expected_layout, appended)
    return load_model(policy_file, "policy file")


def widened_params(model, n_extra: int, n_extra_logits: int = 0) -> dict:
    """The parameters of ``model``'s policy for an observation with ``n_extra`` (>= 0) more entries at its end: the
    layers that read the observation (SB3's MlpPolicy: the first layer of the policy and of the value network)
    get zero weights for them, so that the policy acts and values as before whatever they hold. ``n_extra_logits``
    (>= 0) more action logits at the end of the action head (a new last action dimension) get zero weights and
    bias: its choices start equally likely, and the other dimensions' distributions stay as they were."""
    import torch

    params = model.policy.state_dict()
    for net, head in (("policy_net", "action_net"), ("value_net", "value_net")):
        name = f"mlp_extractor.{net}.0.weight" if f"mlp_extractor.{net}.0.weight" in params else f"{head}.weight"  # no hidden layer: the head
        w = params[name]
        params[name] = torch.cat([w, w.new_zeros(w.shape[0], n_extra)], dim=1)
    w, b = params["action_net.weight"], params["action_net.bias"]
    params["action_net.weight"] = torch.cat([w, w.new_zeros(n_extra_logits, w.shape[1])], dim=0)
    params["action_net.bias"] = torch.cat([b, b.new_zeros(n_extra_logits)])
    return params
