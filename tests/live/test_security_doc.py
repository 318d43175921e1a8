"""The router configuration of docs/live.md ("Security") is one Zenoh accepts (finding 8)."""

from __future__ import annotations

import re
from pathlib import Path

import zenoh

DOC = Path(__file__).resolve().parents[2] / "docs" / "live.md"


def _blocks() -> list[str]:
    text = DOC.read_text()
    return [re.sub(r"^  ", "", b, flags=re.M)
            for b in re.findall(r"```json5\n(.*?)```", text, flags=re.S)]


def test_the_documented_access_control_parses_and_restricts_each_robot() -> None:
    blocks = [b for b in _blocks() if "access_control" in b]
    assert len(blocks) == 1
    conf = zenoh.Config.from_json5(blocks[0])
    acl = conf.get_json("access_control")
    assert '"default_permission":"deny"' in acl.replace(" ", "")
    rules = {r["id"]: r for r in __import__("json").loads(acl)["rules"]}
    assert rules["put-r0"]["key_exprs"][0] == "r0/**" and rules["put-r0"]["flows"] == [
        "ingress"]
    # what the previous documented example used is refused by this Zenoh
    bad = blocks[0].replace('"r0/**"', '"r*/**"')
    try:
        zenoh.Config.from_json5(bad)
    except Exception as exc:  # zenoh.ZError
        assert "may only be preceded" in str(exc)
    else:
        raise AssertionError("zenoh accepted r*/**")
