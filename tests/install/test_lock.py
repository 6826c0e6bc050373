"""The lock (requirements/, written by scripts/lock.py) against pyproject.toml, and the README's table."""

from __future__ import annotations

import importlib.util
import re
import tomllib

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from robo_testing import ROOT

LOCK = ROOT / "requirements"
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def lock_script():
    spec = importlib.util.spec_from_file_location("lock_script", ROOT / "scripts" / "lock.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pins(name: str) -> dict[str, str]:
    found = re.findall(r"^([A-Za-z0-9_.\-]+)==(\S+)", (LOCK / name).read_text(), re.M)
    return {canonicalize_name(n): v for n, v in found}


def declared(*extras: str) -> list[Requirement]:
    specs = PROJECT["dependencies"] + [s for e in extras for s in PROJECT["optional-dependencies"][e]]
    return [Requirement(s) for s in specs]


@pytest.mark.parametrize(("lock", "extras"), [("runtime.txt", ["vla"]),
                                              ("dev.txt", ["vla", "dev", "docs", "slurm", "hdf5"])])
def test_the_lock_pins_every_declared_dependency_inside_its_range(lock, extras):
    locked = pins("torch-cpu.txt") | pins(lock)
    for req in declared(*extras):
        name = canonicalize_name(req.name)
        assert name in locked, f"{lock} lacks {req}: run python3 scripts/lock.py"
        assert req.specifier.contains(locked[name], prereleases=True), f"{lock}: {name}=={locked[name]} not in {req}"


def test_the_main_job_and_the_tests_run_the_same_versions():
    runtime, dev = pins("runtime.txt"), pins("dev.txt")
    assert set(runtime) < set(dev)
    assert {n: v for n, v in runtime.items() if dev[n] != v} == {}


def test_every_pin_has_its_hashes_and_the_unused_dependency_stays_out():
    for path in LOCK.glob("*.txt"):
        entries = re.split(r"\n(?=[A-Za-z0-9])", path.read_text().split("\n", 3)[-1])
        for entry in (e for e in entries if "==" in e):
            assert "--hash=sha256:" in entry, f"{path.name}: {entry.splitlines()[0]} has no hash"
        assert "sentence-transformers" not in pins(path.name), path.name
    assert pins("torch-cpu.txt") == {"torch": "2.13.0+cpu"}  # the CPU build
    assert "torch" not in pins("runtime.txt") and "torch" not in pins("dev.txt")  # TORCH_SPEC can swap it


@pytest.mark.parametrize("overlay", ["aloha", "metaworld"])
def test_an_overlay_pins_its_extra_and_only_what_differs_from_the_base(overlay):
    mine, base = pins(f"{overlay}.txt"), pins("dev.txt")
    for req in (Requirement(s) for s in PROJECT["optional-dependencies"][overlay]):
        assert req.specifier.contains(mine[canonicalize_name(req.name)])
    assert all(base.get(n) != v for n, v in mine.items()), "an overlay repeats a base pin"


def test_the_readme_table_is_the_lock():
    text = (ROOT / "README.md").read_text()
    script = lock_script()
    start, end = text.index(script.TABLE_START), text.index(script.TABLE_END) + len(script.TABLE_END)
    assert text[start:end] == script.tested_with(), "README.md's table is stale: run python3 scripts/lock.py"
    assert f"| mujoco | `>=3.1,<5` | {pins('runtime.txt')['mujoco']} |" in text[start:end]
