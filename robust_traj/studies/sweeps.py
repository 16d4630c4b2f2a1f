"""Sensitivity curves and Monte Carlo campaigns: one profile run through many perturbed
plants, in batches (``simulate_batch``) spread over processes (``spawn`` context).

* grid: every combination of ``NAME=LO:HI:N`` (N values from LO to HI, absolute);
  ``ranged``: the profile is the range plan (``sweep --range NAME=REL --residual-tol``);
* Monte Carlo: N samples, each parameter uniform in nominal x (1 +- REL), independently
  (``NAME=REL``; by default every parameter but the lag ``tau`` and gravity ``g`` at
  +-10 %), seeded.

Every sample gives the transient peak and RMS of the sway during the move, the residual
peak and peak-to-peak in the scenario's window after it and, when the model has an energy,
the residual energy at tf.  Results go to CSV (one row per sample) and PNG.
"""
from __future__ import annotations

import csv
import itertools
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, check_number
from ..measures.metrics import sway_metrics

FIELDS = ("transient_peak", "transient_rms", "residual_peak", "residual_p2p",
          "residual_energy")


@dataclass
class SweepResult:
    scenario: str
    profile: str
    sway: str
    unit: str
    mode: str                # "grid" or "montecarlo"
    names: list
    units: list
    samples: np.ndarray      # (N, len(names)) the swept parameter values
    values: dict             # field -> (N,)
    elapsed_s: float
    workers: int

    def write_csv(self, path):
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(self.names) + [f"{f}" for f in FIELDS])
            for i in range(len(self.samples)):
                w.writerow([f"{x:.10g}" for x in self.samples[i]]
                           + [f"{self.values[f][i]:.10g}" for f in FIELDS])
        return str(path)


def parse_grid(items, plant):
    """``NAME=LO:HI:N`` items -> (names, list of value arrays)."""
    names, axes = [], []
    for item in items:
        name, _, spec = item.partition("=")
        name = name.strip()
        plant.parameter(name)
        parts = spec.split(":")
        if len(parts) != 3:
            raise InputError("--grid", f"expected NAME=LO:HI:N, got {item!r}")
        lo = check_number(f"{name} low", parts[0])
        hi = check_number(f"{name} high", parts[1])
        n = check_number(f"{name} points", parts[2], positive=True)
        if n != int(n) or n < 2:
            raise InputError("--grid", f"{name}: N must be a whole number >= 2, got {parts[2]}")
        names.append(name)
        axes.append(np.linspace(lo, hi, int(n)))
    return names, axes


def parse_spread(items, plant, default=0.1):
    """``NAME=REL`` items -> {name: rel}; none given: every parameter but tau, g at +-10 %."""
    if not items:
        return {q.name: default for q in plant.parameters if q.name not in ("tau", "g")}
    out = {}
    for item in items:
        name, _, rel = item.partition("=")
        plant.parameter(name.strip())
        rel = check_number(f"{name.strip()} spread", rel or default, positive=True)
        if rel >= 1:
            raise InputError("--spread", f"{name}: relative spread must be < 1, got {rel}")
        out[name.strip()] = rel
    return out


def _chunk(args):
    """Worker: simulate one batch, return the per-sample figures (N, len(FIELDS))."""
    plant_spec, P, ref, x0, p0, sway, window, dt, rtol = args
    plant = _plant(plant_spec)
    energy = getattr(plant, "energy", None)

    def outputs(X):
        Xs = X.transpose(1, 0, 2)
        Pp = P.T[:, :, None]
        rows = [plant.sway_numeric(Xs, sway, Pp, p0[:, None, None]),
                energy(Xs, Pp) if energy else np.full(Xs.shape[1:], np.nan)]
        return np.stack(rows, axis=1)

    t, Y = simulate_batch_(plant, P, ref, x0, dt, window, rtol, outputs)
    i_tf = int(np.searchsorted(t, ref.duration - 1e-12))
    out = np.empty((len(P), len(FIELDS)))
    for k in range(len(P)):
        m = sway_metrics(t, Y[k, 0], ref.duration, window)
        out[k, :4] = [m[f] for f in FIELDS[:4]]
        out[k, 4] = Y[k, 1, i_tf]
    return out


_PLANTS: dict = {}


def _plant(spec):
    """The evaluation plant, rebuilt once per process from (model, options)."""
    from ..models import make_plant
    key = (spec[0], tuple(sorted(spec[1].items())))
    if key not in _PLANTS:
        _PLANTS[key] = make_plant(spec[0], **spec[1])
    return _PLANTS[key]


def simulate_batch_(plant, P, ref, x0, dt, window, rtol, outputs):
    from ..simulation.simulate import simulate_batch
    return simulate_batch(plant, P, ref, ref.duration, t_end=ref.duration + window, x0=x0,
                          dt=dt, breakpoints=ref.breakpoints, rtol=rtol, outputs=outputs)


class Progress:
    """A one-line text progress bar on stderr."""

    def __init__(self, total, label, stream=None, width=30):
        self.total, self.label, self.width = total, label, width
        self.stream = stream or sys.stderr
        self.done, self.t0 = 0, time.perf_counter()

    def update(self, n):
        self.done += n
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        self.stream.write(f"\r{self.label} [{bar:<{self.width}}] {self.done}/{self.total} "
                          f"{el:5.1f} s (eta {eta:4.0f} s)")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_sweep(scenario, profile=None, grid=(), montecarlo=0, spread=(), sway=None, seed=0,
              workers=None, chunk=None, dt=1e-3, rtol=1e-10, progress=True,
              ranged=None) -> SweepResult:
    """Run a sweep of one profile of ``scenario`` (a comparison case: crane, beam, joint);
    ``ranged = (ranges, tolerance)``: the range plan (``verified.range_planner``) planned on
    the scenario's planning model instead (its cost sway by default)."""
    from .compare import Comparison
    t0 = time.perf_counter()
    cmp = Comparison(scenario, points=2)
    plant = cmp.eval_plant
    if ranged is not None:
        if profile:
            raise InputError("--profile", "--range sweeps the range plan: leave out --profile")
        label, ref = _range_profile(cmp, *ranged)
        sway = sway or plant.cost_sway
    else:
        profiles = {label: ref for label, ref, _, _ in _select(cmp, profile)}
        label, ref = next(iter(profiles.items()))
    sway = sway or (plant.cost_sway if scenario != "crane" else "paper")
    if sway not in plant.sways:
        raise InputError("--sway", f"unknown sway {sway!r}; known: {', '.join(plant.sways)}")
    base = plant.parameter_dict(cmp.p0)
    names, samples, mode = _samples(plant, base, grid, montecarlo, spread, seed)
    P = np.array([plant.parameter_vector({**base, **dict(zip(names, row))})
                  for row in samples])
    workers = int(workers or os.cpu_count() or 1)
    if workers < 1:
        raise InputError("--workers", f"must be >= 1, got {workers}")
    chunk = int(chunk or max(1, min(125, -(-len(P) // (2 * workers)))))
    x0 = plant.rest_state(cmp.sc.start, cmp.p0)
    spec = (cmp.sc.model, {**cmp.sc.model_options, **(cmp.sc.evaluation_options or {})})
    tasks = [(spec, P[i:i + chunk], ref, x0, cmp.p0, sway, cmp.window, dt, rtol)
             for i in range(0, len(P), chunk)]
    bar = Progress(len(P), f"{scenario}, {label}") if progress else None
    values = np.vstack(_run_chunks(tasks, workers, bar))
    return SweepResult(scenario, label, sway, plant.sways[sway].unit, mode, names,
                       [plant.parameter(k).unit for k in names], samples,
                       {f: values[:, j] for j, f in enumerate(FIELDS)},
                       time.perf_counter() - t0, workers)


def _samples(plant, base, grid, montecarlo, spread, seed):
    """(names, samples (S, len(names)), mode): every combination of ``grid``'s axes, or
    ``montecarlo`` draws uniform within ``spread`` (relative) around ``base``."""
    if bool(grid) == bool(montecarlo):
        raise InputError("sweep", "give either --grid NAME=LO:HI:N ... or --monte-carlo N")
    if grid:
        names, axes = parse_grid(grid, plant)
        return names, np.array(list(itertools.product(*axes))), "grid"
    n = check_number("--monte-carlo", montecarlo, positive=True)
    if n != int(n):
        raise InputError("--monte-carlo", f"must be a whole number, got {montecarlo}")
    rel = parse_spread(spread, plant)
    names = list(rel)
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, 1.0, size=(int(n), len(names)))
    samples = np.array([[base[k] * (1 + rel[k] * u[i, j]) for j, k in enumerate(names)]
                        for i in range(int(n))])
    return names, samples, "montecarlo"


def _run_chunks(tasks, workers, bar) -> list:
    """``_chunk`` of every task, in order: in this process with one worker (or one task),
    else in a spawned pool of ``workers``; ``bar`` (or None) counts the samples done."""
    results = [None] * len(tasks)
    if workers == 1 or len(tasks) == 1:
        for i, task in enumerate(tasks):
            results[i] = _chunk(task)
            if bar:
                bar.update(len(task[1]))
        return results
    ctx = mp.get_context("spawn")
    with ctx.Pool(min(workers, len(tasks))) as pool:
        pending = {i: pool.apply_async(_chunk, (task,)) for i, task in enumerate(tasks)}
        while pending:
            for i in list(pending):
                if pending[i].ready():
                    results[i] = pending.pop(i).get()
                    if bar:
                        bar.update(len(tasks[i][1]))
            time.sleep(0.05)
    return results


def _range_profile(cmp, ranges, tolerance):
    """(label, reference) of the range plan of ``ranges`` within ``tolerance``."""
    from ..planning.reference import PlanReference
    from ..verified.range_planner import plan_over_range
    sc = cmp.sc
    out = plan_over_range(cmp.plant, sc.parameters, ranges, tolerance, start=sc.start,
                          goal=sc.goal, duration=sc.duration_for(tuple(ranges)),
                          window=sc.residual_window)
    if not out.success:
        raise InputError("--residual-tol", out.message)
    unit = out.unit
    label = ("range plan (" + ", ".join(f"{n} +-{100 * r:g} %" for n, r in ranges.items())
             + f", {tolerance:g} {unit})")
    return label, PlanReference(out.plan, label)


def _select(cmp, profile):
    """The profile named ``profile`` (a label of the case's table), planned/designed once."""
    labels = [s[0] + ", " + s[1] for s in cmp.spec.shaped] + [t[0] for t in cmp.spec.tpbvp]
    want = profile or labels[-1]
    if want not in labels:
        raise InputError("--profile", f"unknown profile {want!r}; known: {'; '.join(labels)}")
    keep_shaped = tuple(s for s in cmp.spec.shaped if f"{s[0]}, {s[1]}" == want)
    keep_tpbvp = tuple(t for t in cmp.spec.tpbvp if t[0] == want)
    from dataclasses import replace
    cmp.spec = replace(cmp.spec, shaped=keep_shaped, tpbvp=keep_tpbvp)
    return cmp.profiles()


def write_outputs(result: SweepResult, out_dir) -> list[str]:
    from .plots import sweep_figure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"sweep_{result.scenario}_{result.mode}"
    return [result.write_csv(out / f"{stem}.csv"), sweep_figure(result, out / f"{stem}.png")]
