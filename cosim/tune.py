"""``pneucascade tune``: a seeded search of controller designs, scored on the goal matrix.

The search (repeatable for a given seed, space, config and sample count):

1. Latin hypercube (``scipy.stats.qmc.LatinHypercube``, seeded) for the first 3/4 of the budget;
2. refinement in rounds of :data:`ROUND` candidates: Gaussian steps in the unit cube around the two
   best candidates so far (rank: goals missed, then their summed relative excess, then the
   robustness and smoothness objectives), the step shrinking by 0.6 per round; a choice key jumps
   to a random choice with probability 0.3. A round starts when the previous one has finished,
   so the candidates never depend on which backend or worker finished first.

Each candidate is one campaign task (:mod:`cosim.campaign`): build the config (a cross-key
constraint it breaks makes it ``invalid``), design and generate its C (an exception there makes
it ``synthesis-failed``, with the reason), run the goal matrix (:mod:`cosim.goals`) and the N
plant samples of :mod:`cosim.robustness` (the same N samples, drawn from the seed, for every
candidate). It returns its rows: one per sample, then its summary row.

Files in DIR (docs/campaigns.md): ``campaign.json`` (what the campaign is: config hash, space,
samples, budget, seed, columns; a rerun with other ones is refused), ``results.csv`` (appended, one
write per candidate, as results arrive; keyed by the candidate's hash: a rerun skips the keys
present and drops a torn last line), ``pareto.csv`` and ``best.toml`` (rewritten atomically at
the end).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pneucascade.config import Config, config_hash
from pneucascade.errors import ConfigError

from .goals import GOAL_NAMES, GOALS, OBJECTIVES, Score, pareto_front
from .robustness import Sample, draw_samples
from .space import Space, build_candidate

ROUND = 8                   # candidates per refinement round
LHS_SHARE = 0.75            # of the budget
SAMPLE_COLUMNS = ("tip_mass_kg", "supply_offset_Pa", "friction_scale", "valve_flow_scale", "dead_volume_scale",
                  "noise_scale", "noise_seed", "precision_deg")
BASE_COLUMNS = ("key", "candidate", "phase", "row", "status", "reason", "meets_all", "misses")


def columns(space: Space) -> tuple[str, ...]:
    return BASE_COLUMNS + space.keys + GOAL_NAMES + OBJECTIVES + SAMPLE_COLUMNS


@dataclass(frozen=True)
class CandidateTask:
    """One candidate: the base config, its design values, the plant samples, its index and key."""

    cfg: Config
    values: tuple[tuple[str, Any], ...]
    samples: tuple[Sample, ...]
    index: int
    phase: str
    key: str


def candidate_key(cfg: Config, values: dict[str, Any], n_samples: int, seed: int) -> str:
    """The candidate's hash: base config, design values, samples and seed."""
    blob = json.dumps([config_hash(cfg), sorted((k, _cell(v)) for k, v in values.items()), n_samples, seed])
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _cell(v: Any) -> Any:
    if isinstance(v, (tuple, list)):
        return json.dumps(list(v))
    if isinstance(v, bool):
        return "true" if v else "false"
    return v


def _reason(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{err.__class__.__name__}: {text[0] if text else ''}"[:300]


def evaluate(task: CandidateTask) -> list[dict]:
    """Score one candidate (a campaign task); returns its sample rows, then its summary row."""
    from .goals import nominal_runs, score
    from .robustness import prepare, run_sample

    base = {"key": task.key, "candidate": task.index, "phase": task.phase, **{k: _cell(v) for k, v in task.values}}
    summary = dict(base, row="candidate", meets_all="false")
    try:
        cand = build_candidate(task.cfg, dict(task.values), "tune")
    except ConfigError as err:
        return [dict(summary, status="invalid", reason=f"{err.key}: {err.message}")]
    try:
        from .cascade import design, generated_dir

        design(cand)
        generated_dir(cand)
    except Exception as err:  # noqa: BLE001 - any failure of synthesis or generation is recorded, the search goes on
        return [dict(summary, status="synthesis-failed", reason=_reason(err))]
    try:
        ctx = prepare(cand)
        runs, nominal_precision = nominal_runs(ctx)
        rows, precisions = [], []
        for s in task.samples:
            r = run_sample(ctx, s)
            precisions.append(r.precision_deg)
            rows.append(dict(base, row=f"sample-{s.index}", status="ok" if r.error is None else "simulation-failed",
                             reason=r.error or "", precision_deg=r.precision_deg,
                             **{k: getattr(s, k) for k in SAMPLE_COLUMNS[:-1]}))
    except Exception as err:  # noqa: BLE001 - a controller or plant failure of one candidate is recorded
        return [dict(summary, status="simulation-failed", reason=_reason(err))]
    sc = score(runs, precisions, nominal_precision)
    summary.update(status="ok", reason="", meets_all="true" if sc.meets_all else "false", misses=";".join(sc.misses),
                   **sc.values, **sc.objectives)
    return rows + [summary]


def score_of_row(row: dict) -> Score:
    """The :class:`Score` of a summary row read back from results.csv."""
    values = {g: float(row[g]) for g in GOAL_NAMES}
    misses = tuple(m for m in row["misses"].split(";") if m)
    return Score(values=values, misses=misses, objectives={o: float(row[o]) for o in OBJECTIVES})


def rank(row: dict) -> tuple:
    sc = score_of_row(row)
    return (len(sc.misses), sc.excess, sc.objectives["robust_precision_deg"], sc.objectives["valve_tv_V_per_s"],
            int(row["candidate"]))


class ResultStore:
    """DIR/results.csv, appended one candidate at a time, with DIR/campaign.json saying what it holds."""

    def __init__(self, out: Path, meta: dict, header: tuple[str, ...]) -> None:
        self.out, self.header = out, header
        self.csv = out / "results.csv"
        meta_path = out / "campaign.json"
        if out.exists() and not out.is_dir():
            raise ConfigError("--out", str(out), "is an existing file; give a folder")
        if meta_path.exists():
            try:
                old = json.loads(meta_path.read_text())
            except (OSError, ValueError):
                raise ConfigError("--out", str(meta_path), "is not a campaign.json written by pneucascade tune") from None
            if old != meta:
                differs = sorted(k for k in set(old) | set(meta) if old.get(k) != meta.get(k))
                raise ConfigError("--out", str(out), f"holds another campaign (its {', '.join(differs)} differ); "
                                  "give a new folder, or the same config, space, --samples, --budget and --seed to resume")
        elif self.csv.exists() or (out / "pareto.csv").exists() or (out / "best.toml").exists():
            raise ConfigError("--out", str(out), "has results.csv, pareto.csv or best.toml but no campaign.json: "
                              "not written by pneucascade tune, left alone; give another folder")
        try:
            out.mkdir(parents=True, exist_ok=True)
            if not meta_path.exists():
                write_atomic(meta_path, json.dumps(meta, indent=1) + "\n")
            self.rows = self._load()
        except OSError as err:
            raise ConfigError("--out", str(out), f"cannot be written ({err.strerror or err})") from None

    def _load(self) -> list[dict]:
        if not self.csv.exists():
            with open(self.csv, "w", newline="") as f:
                csv.writer(f).writerow(self.header)
            return []
        text = self.csv.read_text()
        if not text.endswith("\n"):          # a write torn by a kill: drop the partial line
            text = text[: text.rfind("\n") + 1]
            with open(self.csv, "r+") as f:
                f.truncate(len(text.encode()))
        reader = csv.DictReader(io.StringIO(text))
        if tuple(reader.fieldnames or ()) != self.header:
            raise ConfigError("--out", str(self.csv), "has other columns than this campaign's; give a new folder")
        rows = list(reader)
        done = {r["key"] for r in rows if r["row"] == "candidate"}
        return [r for r in rows if r["key"] in done]   # a candidate without its summary row runs again

    def append(self, rows: list[dict]) -> None:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.header, restval="", lineterminator="\n")
        for r in rows:
            w.writerow(r)
        with open(self.csv, "a", newline="") as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())
        self.rows.extend({k: str(r.get(k, "")) for k in self.header} for r in rows)

    def summaries(self) -> dict[str, dict]:
        return {r["key"]: r for r in self.rows if r["row"] == "candidate"}


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


@dataclass(frozen=True)
class TuneResult:
    out: Path
    candidates: int
    resumed: int
    ok: int
    meeting_all: int
    best: dict | None
    pareto: int


def run_tune(cfg: Config, space: Space, out: Path, *, samples: int, budget: int, seed: int = 0,
             scheduler: str | None = None, jobs: int = 0,
             progress: Callable[[int, int], None] | None = None) -> TuneResult:
    """Run (or resume) the campaign into ``out``; see the module docstring."""
    from scipy.stats import qmc

    from .campaign import run_tasks

    header = columns(space)
    meta = {"tool": "pneucascade tune", "config": cfg.name, "config_hash": config_hash(cfg), "samples": samples,
            "seed": seed, "budget": budget, "space": [{"key": d.key, "scale": d.scale,
                                     "low": d.low if math.isfinite(d.low) else None,
                                     "high": d.high if math.isfinite(d.high) else None,
                                     "choices": [_cell(c) for c in d.choices]} for d in space.dims],
            "columns": list(header)}
    meta = json.loads(json.dumps(meta))    # as it reads back (tuples -> lists)
    store = ResultStore(out, meta, header)
    draws = tuple(draw_samples(samples, seed))
    n_lhs = max(1, min(budget, math.ceil(LHS_SHARE * budget)))
    d = len(space.dims)
    plan: dict[int, np.ndarray] = {}
    done = [0]
    resumed = [0]

    made: list[str] = []

    def make(index: int, phase: str, u: np.ndarray) -> CandidateTask:
        plan[index] = u
        values = space.values(u)
        key = candidate_key(cfg, values, samples, seed)
        made.append(key)
        return CandidateTask(cfg=cfg, values=tuple(values.items()), samples=draws, index=index, phase=phase, key=key)

    def run_phase(tasks: list[CandidateTask]) -> None:
        have = store.summaries()
        todo = [t for t in tasks if t.key not in have]
        resumed[0] += len(tasks) - len(todo)
        done[0] += len(tasks) - len(todo)
        if progress and len(todo) < len(tasks):
            progress(done[0], budget)
        for _, rows in run_tasks(evaluate, todo, scheduler=scheduler, jobs=jobs, chunk=1):
            store.append(rows)
            done[0] += 1
            if progress:
                progress(done[0], budget)

    lhs = qmc.LatinHypercube(d=d, rng=np.random.default_rng([seed, 0])).random(n_lhs)
    run_phase([make(i, "lhs", lhs[i]) for i in range(n_lhs)])
    index, rnd = n_lhs, 0
    eps = math.nextafter(1.0, 0.0)
    while index < budget:
        n = min(ROUND, budget - index)
        rng = np.random.default_rng([seed, 1, rnd])
        have = store.summaries()      # only the candidates planned so far: a resumed run sees what a fresh one saw
        ok = sorted((have[k] for k in made if k in have and have[k]["status"] == "ok"), key=rank)
        bases = [plan[int(r["candidate"])] for r in ok[:2]]
        sigma = 0.15 * 0.6 ** rnd
        tasks = []
        for j in range(n):
            if bases:
                u = np.clip(bases[j % len(bases)] + rng.normal(0.0, sigma, d), 0.0, eps)
                for k, dim in enumerate(space.dims):
                    if dim.scale == "choice" and rng.uniform() < 0.3:
                        u[k] = rng.uniform()
            else:                                    # nothing worked yet: keep exploring
                u = rng.uniform(size=d)
            tasks.append(make(index + j, "refine", u))
        run_phase(tasks)
        index += n
        rnd += 1
    return _finish(cfg, space, store, resumed[0], made)


def _finish(cfg: Config, space: Space, store: ResultStore, resumed: int, made: list[str]) -> TuneResult:
    have = store.summaries()
    summaries = [have[k] for k in dict.fromkeys(made) if k in have]
    ok = sorted((r for r in summaries if r["status"] == "ok"), key=lambda r: int(r["candidate"]))
    points = [tuple(float(r[o]) for o in OBJECTIVES) for r in ok]
    front = [ok[i] for i in pareto_front(points)]
    pareto_cols = ("candidate", "key", *space.keys, *OBJECTIVES, "meets_all", "misses")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=pareto_cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in front:
        w.writerow(r)
    write_atomic(store.out / "pareto.csv", buf.getvalue())
    best = min(ok, key=rank) if ok else None
    write_atomic(store.out / "best.toml", _best_toml(cfg, space, best, len(summaries)))
    return TuneResult(out=store.out, candidates=len(summaries), resumed=resumed, ok=len(ok),
                      meeting_all=sum(r["meets_all"] == "true" for r in ok), best=best, pareto=len(front))


def _toml_value(text: str) -> str:
    try:
        v = json.loads(text)
    except ValueError:
        return json.dumps(text)
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf" if v < 0 else "nan"
    return json.dumps(v)


def _best_toml(cfg: Config, space: Space, best: dict | None, n: int) -> str:
    lines = [f"# pneucascade tune: best of {n} candidates for config {cfg.name!r} (config hash {config_hash(cfg)[:12]})"]
    if best is None:
        lines += ["# no candidate was designed and simulated successfully (see results.csv, column reason)",
                  "[best]", "found = false", ""]
        return "\n".join(lines)
    sc = score_of_row(best)
    status = "meets every goal" if sc.meets_all else f"closest candidate; misses {', '.join(sc.misses)}"
    sets = " ".join(f"--set {k}={_toml_value(best[k])}" for k in space.keys)
    lines += [f"# {status}", f"# apply: pneucascade simulate CONFIG --scenario pulse {sets}", "",
              "[best]", "found = true", f"candidate = {int(best['candidate'])}", f"key = {json.dumps(best['key'])}",
              f"meets_every_goal = {'true' if sc.meets_all else 'false'}",
              f"misses = {json.dumps(list(sc.misses))}", "", "[best.values]"]
    lines += [f"{json.dumps(k)} = {_toml_value(best[k])}" for k in space.keys]
    lines += ["", "[best.goals]  # worst value over the goal's runs, and its limit"]
    lines += [f"{g.name} = {{ value = {_toml_value(best[g.name])}, limit = {g.limit!r} }}" for g in GOALS]
    lines += ["", "[best.objectives]"] + [f"{o} = {_toml_value(best[o])}" for o in OBJECTIVES] + [""]
    return "\n".join(lines)
