"""docs/environments.md, generated from the env docstrings so the two never disagree.

    python -m cfr_gym.envs.docs > docs/environments.md

A test checks that the committed file equals what this prints.
"""

from __future__ import annotations

import inspect

from cfr_gym.envs.parking import CFRParkingEnv
from cfr_gym.envs.path_follow import CFRPathFollowEnv


def environments_markdown() -> str:
    """The env docstrings as one markdown page (their ``##`` sections become ``###``)."""
    parts = [
        "# The environments",
        "",
        "Generated from the env docstrings by `python -m cfr_gym.envs.docs`; `help(env.unwrapped)` shows the same.",
        "",
    ]
    for env_id, cls in (("CFRParking-v0", CFRParkingEnv), ("CFRPathFollow-v0", CFRPathFollowEnv)):
        doc = inspect.cleandoc(cls.__doc__ or "")
        summary, _, body = doc.partition("\n")
        parts += [f"## {env_id}", "", summary, ("\n" + body.strip()).replace("\n## ", "\n### "), ""]
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    print(environments_markdown(), end="")
