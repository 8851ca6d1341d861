"""The wheel and the source distribution are whole.

The repository root is the package (``package_dir = feeddrive = .``), so ``setup.cfg`` lists the
subpackages by hand and an editable install works whatever that list says. These tests build
the wheel and the sdist from a copy of the working tree, with the installed setuptools and wheel
and no network (PEP 517 hooks of ``setuptools.build_meta`` called directly), and check:

* every folder with an ``__init__.py`` (but ``tests/``, ``bench/``, build and hidden folders) is
  in ``setup.cfg`` and in the wheel as ``feeddrive/<folder>/``, with all its modules;
* ``machines/*.toml`` are in the wheel and the sdist;
* the sdist carries what ``README.md`` links locally and every page and figure of ``docs/``;
* the wheel, installed alone into a folder, runs: its console entry point, the command line and a
  module path of the previous layout.
"""
from __future__ import annotations

import configparser
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: top-level folders that are not part of the installed package
NOT_PACKAGED = {"tests", "bench", "build", "dist", "results", "docs", "__pycache__"}
BUILD_TIMEOUT_S = 120


def _skipped(path: Path) -> bool:
    rel = path.relative_to(ROOT).parts
    return bool(rel) and (rel[0] in NOT_PACKAGED or any(p.startswith(".") or p.endswith(".egg-info")
                                                         or p == "__pycache__" for p in rel))


def package_dirs() -> dict[str, Path]:
    """``{"feeddrive.control": ROOT / "control", ...}`` for every folder with an ``__init__.py``."""
    out = {}
    for init in sorted(ROOT.rglob("__init__.py")):
        d = init.parent
        if _skipped(d):
            continue
        rel = d.relative_to(ROOT).parts
        if all((ROOT.joinpath(*rel[:i]) / "__init__.py").is_file() for i in range(len(rel))):
            out[".".join(("feeddrive",) + rel)] = d
    return out


def _setup_cfg_packages() -> list[str]:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg", encoding="utf-8")
    return [p.strip() for p in cfg["options"]["packages"].split() if p.strip()]


def test_setup_cfg_lists_every_subpackage():
    listed = set(_setup_cfg_packages())
    found = package_dirs()
    missing = sorted(set(found) - listed)
    assert not missing, ("setup.cfg [options] packages misses "
                         + ", ".join(f"{n} ({found[n].relative_to(ROOT)}/__init__.py)" for n in missing)
                         + ": add it to the list, or the wheel will not contain it")
    stale = sorted(listed - set(found))
    assert not stale, f"setup.cfg [options] packages lists {', '.join(stale)}, which has no __init__.py"


@pytest.fixture(scope="module")
def dists(tmp_path_factory):
    """(wheel names, sdist names without the top folder) built from a copy of the working tree."""
    try:
        import setuptools  # noqa: F401
    except ImportError:
        pytest.fail("building the wheel needs setuptools and wheel: pip install -e '.[test]'")
    tmp = tmp_path_factory.mktemp("packaging")
    src, out = tmp / "src", tmp / "dist"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", "results",
        ".cache", "*.pyc"))
    out.mkdir()
    for hook in ("build_wheel", "build_sdist"):
        code = f"from setuptools import build_meta; build_meta.{hook}({str(out)!r})"
        r = subprocess.run([sys.executable, "-I", "-c", code], cwd=src, capture_output=True, text=True,
                           timeout=BUILD_TIMEOUT_S)
        assert r.returncode == 0, f"setuptools.build_meta.{hook} failed:\n{r.stderr[-3000:]}"
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, f"expected one wheel and one sdist in {out}: {list(out.iterdir())}"
    with zipfile.ZipFile(wheels[0]) as z:
        wheel = set(z.namelist())
    with tarfile.open(sdists[0]) as t:
        names = [m.name for m in t.getmembers() if m.isfile()]
    top = names[0].split("/", 1)[0]
    sdist = {n.split("/", 1)[1] for n in names if n.startswith(top + "/")}
    return wheel, sdist, wheels[0]


def test_wheel_contains_every_subpackage_with_its_modules(dists):
    wheel, _, _ = dists
    for name, d in package_dirs().items():
        prefix = "/".join(name.split("."))
        assert f"{prefix}/__init__.py" in wheel, f"the wheel misses {name} ({prefix}/__init__.py)"
        for module in sorted(d.glob("*.py")):
            assert f"{prefix}/{module.name}" in wheel, f"the wheel misses {prefix}/{module.name}"


def test_wheel_contains_the_machine_files_and_nothing_of_tests_or_bench(dists):
    wheel, _, _ = dists
    machines = sorted((ROOT / "machines").glob("*.toml"))
    assert machines
    for f in machines:
        assert f"feeddrive/machines/{f.name}" in wheel, f"the wheel misses feeddrive/machines/{f.name}"
    stray = sorted(n for n in wheel if n.startswith(("feeddrive/tests/", "feeddrive/bench/", "feeddrive/docs/")))
    assert not stray, f"the wheel contains files that are not part of the package: {stray[:5]}"


def _readme_local_links() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    return sorted({link.split("#", 1)[0] for link in links
                   if not re.match(r"[a-z][a-z0-9+.-]*:", link) and not link.startswith("#")})


def test_sdist_carries_readme_links_docs_and_machine_files(dists):
    _, sdist, _ = dists
    links = _readme_local_links()
    assert "docs/fig5_positioning.png" in links and "docs/index.md" in links
    docs = [f"docs/{p.name}" for p in sorted((ROOT / "docs").iterdir()) if p.suffix in (".md", ".png")]
    machines = [f"machines/{p.name}" for p in sorted((ROOT / "machines").glob("*.toml"))]
    for path in links + docs + machines + ["README.md", "setup.cfg", "pyproject.toml"]:
        assert (ROOT / path).is_file(), f"README.md links {path}, which does not exist"
        assert path in sdist, f"the sdist misses {path} (add it to MANIFEST.in)"


def test_installed_wheel_runs(dists, tmp_path):
    """The wheel installed without the working tree: ``feeddrive`` imports from the install, its
    console script names the entry point, which runs ``check`` on the shipped machine."""
    _, _, wheel = dists
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", "--target",
                        str(target), str(wheel)], capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert r.returncode == 0, r.stderr[-3000:]
    (info,) = target.glob("feeddrive-*.dist-info")
    scripts = configparser.ConfigParser()
    scripts.read(info / "entry_points.txt", encoding="utf-8")
    assert scripts["console_scripts"]["feeddrive"].strip() == "feeddrive.cli.main:main"
    code = ("import sys, warnings, feeddrive\n"
            f"assert feeddrive.__file__.startswith({str(target)!r}), feeddrive.__file__\n"
            "from feeddrive.cli.main import main\n"
            "with warnings.catch_warnings():\n"
            "    warnings.simplefilter('ignore', DeprecationWarning)\n"
            "    from feeddrive.studies.cli import main as former\n"
            "assert former is main\n"
            "sys.exit(main(['check']))\n")
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(target)
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                       timeout=BUILD_TIMEOUT_S)
    shipped = target / "feeddrive" / "machines" / "reference.toml"
    assert r.returncode == 0 and r.stdout.startswith(f"OK {shipped}:"), r.stdout + r.stderr[-3000:]


def test_the_longest_files_run_first_exist():
    """Every file :data:`tests.conftest.LONGEST_FILES` puts first is a test file of the suite (a
    renamed file would drop out of the order silently), and ``make test`` keeps that order."""
    from pathlib import Path

    from conftest import LONGEST_FILES

    here = Path(__file__).parent
    assert len(set(LONGEST_FILES)) == len(LONGEST_FILES)
    assert [n for n in LONGEST_FILES if not (here / n).is_file()] == []
    assert "--no-loadscope-reorder" in (here.parent / "Makefile").read_text()
