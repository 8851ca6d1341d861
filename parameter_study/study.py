"""Parameter studies: a study function run for every case of a parameter space (:mod:`.space`),
declared in Python or in a study file (:mod:`.loader`).

Python
------
>>> from feeddrive.parameter_study import ParameterStudy, RandomSample, Uniform
>>> study = ParameterStudy("lumped_modes",
...                        grid={"y_axis.screw_stiffness": [3e8, 4e8]},
...                        random=RandomSample(2, seed=1, ranges={"bridge.inertia": Uniform(200.0, 300.0)}))
>>> len(study.cases())
4
>>> result = study.run(executor="serial", cache=False, progress=False)   # doctest: +SKIP
>>> result.table.plot("f_A_hz", over="bridge.inertia")                   # doctest: +SKIP

Every case's machine is validated before anything is computed: a bad key or value raises
:class:`~feeddrive.MachineConfigError` naming the key and the case. A finished case is cached (see
:class:`~feeddrive.parameter_study.results.CaseCache`); a failing case is recorded with its error and the
study goes on.
"""
from __future__ import annotations

import copy
import datetime as _dt
import hashlib
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence


from .. import __version__
from ..config.design_model import describe as describe_design_model
from ..config.machine import Machine, MachineConfigError
from ..config.reader import load_machine, machine_file, reference_machine_path, shipped_machines
from .loader import read_study_file
from .space import ParameterSpace, Case, RandomSample, StudyConfigError, _plain
from .tasks import CaseOutcome, CaseTask, check_metrics, execute_case
from .executor_base import Executor, check_timeout
from .executors import make_executor
from .registry import StudyRegistry, resolve_study, study_identity
from .results import TABLE_COLUMNS, CaseCache, CaseResult, RunInfo, StudyResult, StudyTable, case_key, study_code_digest

__all__ = ["ParameterStudy", "load_study"]


# ----------------------------------------------------------------------- distributions ---


# ------------------------------------------------------------------------------ space ---


# ------------------------------------------------------------------------------ study ---
def _file_sha256(path: Path | None) -> str:
    if path is None:
        return ""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def _source_file(machine: Machine) -> Path | None:
    """The file ``machine`` was loaded from, if it still holds the same description."""
    for cand in (Path(machine.source), Path(reference_machine_path()).parent / machine.source):
        try:
            if cand.is_file() and load_machine(cand).digest() == machine.digest():
                return cand
        except (OSError, ValueError):
            pass
    return None


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


@dataclass
class ParameterStudy:
    """A study function run over a parameter space.

    Parameters
    ----------
    study : str or callable
        A registered name (see :mod:`feeddrive.parameter_study.registry`), an import path
        ``"package.module:function"`` or a top-level function ``f(machine, settings) -> dict``.
    machine : Machine, path or the name of a shipped machine, optional
        The base machine (default: the shipped reference machine; names:
        :func:`feeddrive.shipped_machines`).
    settings : dict, optional
        Settings passed to the study function (``settings.*`` keys of a case override them).
    parameters, grid : dict, optional
        Dotted key -> list of values (zipped / crossed; see the module docstring).
    random : RandomSample, optional
    name : str, optional
        Title for reports (default: the study name).
    registry : StudyRegistry, optional
        Where study names are looked up (default: :func:`~feeddrive.parameter_study.registry.default_registry`).
    source : str
        Where the declaration came from (a study file), for reports.
    timeout : float, optional
        Per-case timeout in seconds (a study file's ``timeout_s``); :meth:`run` uses it unless
        given its own.
    """
    study: str | Callable
    machine: Machine | str | os.PathLike | None = None
    settings: Mapping[str, Any] = field(default_factory=dict)
    parameters: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    random: RandomSample | None = None
    name: str | None = None
    registry: StudyRegistry | None = None
    source: str = "<python>"
    machine_file: Path | None = None
    timeout: float | None = None

    def __post_init__(self):
        if self.machine is None or (isinstance(self.machine, str) and self.machine in shipped_machines()):
            self.machine_file = machine_file("reference" if self.machine is None else self.machine)
            self.machine = load_machine(self.machine_file)
        elif isinstance(self.machine, (str, os.PathLike)):
            self.machine_file = Path(self.machine)
            self.machine = load_machine(self.machine_file)
        elif not isinstance(self.machine, Machine):
            raise ValueError(f"machine: expected a Machine, a machine file or a shipped machine's name "
                             f"({', '.join(shipped_machines())}), got {self.machine!r}")
        elif self.machine_file is None:
            self.machine_file = _source_file(self.machine)
        if not isinstance(self.settings, Mapping):
            raise StudyConfigError(self.source, "settings", f"expected a table, got {self.settings!r}")
        self.settings = _plain(self.settings)
        try:
            self.timeout = check_timeout(self.timeout)
        except ValueError as exc:
            raise StudyConfigError(self.source, "timeout", str(exc).removeprefix("timeout: ")) from None
        self.space  # validate now

    @property
    def space(self) -> ParameterSpace:
        """The :class:`ParameterSpace` of ``parameters``, ``grid`` and ``random`` (validated)."""
        return ParameterSpace(dict(self.parameters), dict(self.grid), self.random)

    @property
    def title(self) -> str:
        if self.name:
            return self.name
        return self.study if isinstance(self.study, str) else study_identity(self.study)

    def cases(self) -> tuple[Case, ...]:
        """The cases of the study (see :meth:`ParameterSpace.cases`)."""
        return self.space.cases()

    @classmethod
    def from_toml(cls, path: str | os.PathLike, *, machine: Machine | str | os.PathLike | None = None,
                  registry: StudyRegistry | None = None) -> "ParameterStudy":
        """Read a study file (format: module docstring); ``machine`` overrides the file's machine."""
        return load_study(path, machine=machine, registry=registry)

    # -- running -----------------------------------------------------------------------------
    def run(self, out_dir: str | os.PathLike | None = None, *, executor: str | Executor | None = None,
            workers: int | None = None, scheduler: str | None = None,
            cache: bool | str | os.PathLike | CaseCache = True, progress: bool = True,
            figures: bool = True, timeout: float | None = None) -> StudyResult:
        """Run every case not yet in the cache and collect the table.

        Parameters
        ----------
        out_dir : path, optional
            Write ``cases.csv``, figures, ``summary.json`` and ``report.md`` there.
        executor : {"processes", "serial", "dask"} or Executor, optional
            Default ``"processes"`` (``"dask"`` when a ``scheduler`` is given).
        workers : int, optional
            Local worker processes (processes, Dask LocalCluster).
        scheduler : str, optional
            Dask scheduler address.
        cache : bool, path or CaseCache
            ``True``: the default case cache; a folder or a :class:`CaseCache`; ``False``: none.
        progress : bool
            Show a progress bar (tqdm, on stderr).
        figures : bool
            Plot every metric over every varied numeric parameter into ``out_dir``.
        timeout : float, optional
            Per-case limit, s (default: the study's ``timeout``, else none). A case that runs longer
            fails with ``TimeoutError: timeout after N s`` and is not cached. ``processes``: its
            worker is killed and replaced; ``dask``: the future is cancelled and its worker
            restarted where possible; ``serial``: ``SIGALRM`` (POSIX main thread; a blocking call
            into compiled code is interrupted only when it returns). See
            :mod:`feeddrive.parameter_study.executors`.

        Returns
        -------
        StudyResult

        Raises
        ------
        MachineConfigError
            A case sets an unknown key or an invalid value (nothing has been computed).
        ValueError
            Unknown study, bad executor arguments.
        KeyboardInterrupt
            After recording (and caching) the cases that finished before it.
        """
        name, func = resolve_study(self.study, self.registry)
        started, t0 = _now(), time.perf_counter()
        store = None if cache is False or cache is None else (cache if isinstance(cache, CaseCache)
                                                              else CaseCache(None if cache is True else cache))
        cases = self.cases()
        tasks, keys = self._tasks(cases, name, func, store is not None)
        results = self._cached_results(cases, keys, name, store)
        n_cached = len(results)
        todo = [t for t in tasks if t.index not in results]
        executor_desc = self._execute(todo, cases, keys, results, store, name, executor, workers, scheduler, progress,
                                      self.timeout if timeout is None else timeout)
        table = StudyTable(self.space.keys, list(results.values()))
        info = self._run_info(name, func, table, n_cached, started, t0,
                              executor_desc if todo else "none (all cases from the cache)")
        result = StudyResult(table, info)
        if out_dir is None:
            return result
        return StudyResult(table, info, Path(out_dir), result.save(out_dir, figures=figures))

    def _tasks(self, cases, name: str, func, cached: bool) -> tuple[list[CaseTask], list[str]]:
        """The task and the cache key of every case; every case's machine validated first."""
        base: Machine = self.machine  # type: ignore[assignment]
        columns = (*TABLE_COLUMNS, *self.space.keys)  # metric names must differ from these
        code = study_code_digest(func) if cached else ""
        tasks: list[CaseTask] = []
        keys: list[str] = []
        for case in cases:
            mv = case.machine_values()
            try:
                m = base.with_values(mv) if mv else base
            except MachineConfigError as exc:
                raise MachineConfigError(exc.source, exc.key, f"{exc.problem} (study case {case.index}: "
                                         f"{_short(case.values)})") from None
            settings = case.settings(self.settings)
            keys.append(case_key(machine_digest=m.digest(), study=name, settings=settings, version=__version__,
                                 code=code))
            tasks.append(CaseTask(case.index, name, func, m.to_dict(), f"{base.source} case {case.index}", settings,
                                  columns))
        return tasks, keys

    def _cached_results(self, cases, keys, name: str, store: CaseCache | None) -> dict[int, CaseResult]:
        """The cases found in the cache (a record that a case may not return is rejected)."""
        results: dict[int, CaseResult] = {}
        if store is None:
            return results
        columns = (*TABLE_COLUMNS, *self.space.keys)
        for case, key in zip(cases, keys):
            rec = store.load(key)
            if rec is not None:
                try:  # a record from another version may hold what a case may not return
                    check_metrics(name, rec["metrics"], columns)
                except (TypeError, ValueError) as exc:
                    store.reject(key, str(exc))
                    continue
                timing = rec.get("timing")
                results[case.index] = CaseResult(case.index, case.values, "ok", rec["metrics"],
                                                 seconds=float(rec.get("seconds", 0.0)), cached=True, key=key,
                                                 timing=timing if isinstance(timing, dict) else {})
        return results

    def _execute(self, todo, cases, keys, results, store, name, executor, workers, scheduler, progress,
                 timeout) -> str:
        """Run the ``todo`` tasks on the executor and record each into ``results`` as it finishes
        (and into the cache); the executor's description."""
        from tqdm.auto import tqdm

        ex = make_executor(executor, workers=workers, scheduler=scheduler)
        bar = tqdm(total=len(cases), initial=len(results), desc=self.title, unit="case", disable=not progress,
                   file=sys.stderr, dynamic_ncols=True)
        n_failed = 0

        def take(pos, outcome, exc):
            nonlocal n_failed
            task = todo[pos]
            if exc is not None:  # infrastructure failure (worker lost, timeout, pickling, ...)
                outcome = CaseOutcome(task.index, False, error_type=type(exc).__name__,
                                      error_message=" ".join(str(exc).split()) or repr(exc))
            res = self._record(cases[task.index], keys[task.index], outcome, store, name)
            results[task.index] = res
            n_failed += not res.ok
            bar.update(1)
            if n_failed:
                bar.set_postfix(failed=n_failed, refresh=False)

        try:
            with ex:
                try:
                    for item in ex.imap_unordered(execute_case, todo, timeout=timeout):
                        take(*item)
                except KeyboardInterrupt:  # keep what finished meanwhile, then stop
                    for item in ex.drain():
                        if todo[item[0]].index not in results:
                            take(*item)
                    raise
                return ex.describe()
        finally:
            bar.close()

    def _run_info(self, name, func, table, n_cached, started, t0, executor_desc) -> RunInfo:
        base: Machine = self.machine  # type: ignore[assignment]
        return RunInfo(
            title=self.title, study=name, study_function=study_identity(func), machine_name=base.name,
            machine_source=base.source, machine_digest=base.digest(),
            machine_file=str(self.machine_file) if self.machine_file else "",
            machine_file_sha256=_file_sha256(self.machine_file), version=__version__,
            settings=copy.deepcopy(self.settings), space=self.space.describe(),
            executor=executor_desc, started=started, finished=_now(), wall_seconds=time.perf_counter() - t0,
            n_cases=len(table), n_ok=len(table.succeeded), n_failed=len(table.failed), n_cached=n_cached,
            python=platform.python_version(), platform=platform.platform(terse=True),
            design_model=describe_design_model(base))

    @staticmethod
    def _record(case: Case, key: str, outcome: CaseOutcome, store: CaseCache | None, study: str) -> CaseResult:
        if outcome.ok:
            if store is not None:
                store.store(key, {"study": study, "parameters": dict(case.values), "metrics": dict(outcome.metrics),
                                  "seconds": outcome.seconds, "timing": dict(outcome.timing), "version": __version__,
                                  "finished": _now()})
            return CaseResult(case.index, case.values, "ok", dict(outcome.metrics), seconds=outcome.seconds, key=key,
                              timing=dict(outcome.timing))
        return CaseResult(case.index, case.values, "failed", {}, outcome.error_type, outcome.error_message,
                          outcome.seconds, key=key, traceback=outcome.traceback, timing=dict(outcome.timing))


def _short(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "no variation"



def load_study(path: str | os.PathLike, *, machine: Machine | str | os.PathLike | None = None,
               registry: StudyRegistry | None = None) -> ParameterStudy:
    """Read a study TOML file (format: :mod:`.loader`) into a :class:`ParameterStudy` whose study
    names are looked up in ``registry``; ``path``, ``machine`` and the errors as
    :func:`~.loader.read_study_file` (a problem with the declared space names the file too)."""
    kw = read_study_file(path, machine=machine)
    src = kw["source"]
    try:
        return ParameterStudy(**kw, registry=registry)
    except StudyConfigError as exc:
        if exc.source == src:
            raise
        raise StudyConfigError(src, f"{exc.source}.{exc.key}" if exc.source in ("parameters", "grid", "random")
                               else exc.key, exc.problem) from None
