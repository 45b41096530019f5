"""Shared helpers: the repository's folders, the real data beside it, the CLI binary."""

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"


def shared(rel):
    """`../shared/data/<rel>`, or skip (fail with BIMANUAL_REQUIRE_SHARED=1, as the Rust tests)."""
    p = SHARED / rel
    if p.exists():
        return p
    if os.environ.get("BIMANUAL_REQUIRE_SHARED") == "1":
        pytest.fail(f"{p} is absent and BIMANUAL_REQUIRE_SHARED=1: the test would have skipped")
    pytest.skip(f"{p} is absent (the shared real-data folder is not beside this checkout)")


def cli_binary():
    """The CLI to compare with: $BIMANUAL_CLI, else target/debug or target/release of this
    checkout. Missing: skip, or fail with BIMANUAL_REQUIRE_CLI=1 (set by .ci/run)."""
    given = os.environ.get("BIMANUAL_CLI")
    candidates = [Path(given)] if given else [ROOT / "target" / "debug" / "bimanual", ROOT / "target" / "release" / "bimanual"]
    for c in candidates:
        if c.exists():
            return c
    if os.environ.get("BIMANUAL_REQUIRE_CLI") == "1":
        pytest.fail(f"no bimanual binary at {candidates} and BIMANUAL_REQUIRE_CLI=1")
    pytest.skip(f"no bimanual binary at {candidates}: build it with `cargo build`")


def run_cli(*args, check=True):
    """Runs the CLI; returns (exit status, stdout, stderr)."""
    p = subprocess.run([str(cli_binary()), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode not in (0, 3):
        raise AssertionError(f"bimanual {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
    return p.returncode, p.stdout, p.stderr


def read_json(path):
    with open(path) as f:
        return json.load(f)


def base_tips_toml(tmp_path, name, urdf, base, left, right):
    """A TOML naming only the URDF, the base and the tips (what a new user writes)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nurdf = "{urdf}"\n[left]\nbase = "{base}"\ntip = "{left}"\n[right]\nbase = "{base}"\ntip = "{right}"\n'
    )
    return path
