"""The papers' comparisons: every profile of a case evaluated with the same yardstick.

Cases (the papers' Tables 1-4 and the 2016 paper's joint figures):

* ``crane`` (2023, Sect. 4): NZV and ZVD (cascaded over both linearised modes, impulse times
  rounded to the scenario's 1 ms sample) shaping harmonic and poly5 profiles, and the
  robust TPBVP (robust to L1) with beta = 0, 20, 50; sway in both measures (``paper``,
  ``physical``); perturbed plant L1 + 20 %.
* ``beam`` (2023, Sect. 5): the same seven profiles, planned/designed on the one-element
  model, evaluated on the scenario's evaluation model (two elements); m_p + 50 %.
* ``joint`` (2016): TPBVP nominal (2 s), nominal bounded (|u| <= 2.5 Nm), robust to k
  (3.75 s) and robust bounded; k + 30 %; residual energy E = T + k (d^2/2 + d^4/4).

Every number is re-simulated (``simulate_batch``, DOP853, rtol 1e-10) through the nonlinear
evaluation model with the lag; the residual is the peak |sway| in the scenario's window after
tf.  Sensitivity curves sweep the uncertain parameter; the "Monte Carlo" bars (the papers'
Figs. 6 and 12) perturb each parameter by -/+ its range, one at a time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..shaping.profiles import shaped_profile
from ..errors import InputError, PlanningError
from ..models.modes import linearised_modes
from ..models.scenarios import load_scenario
from ..measures.metrics import actual_input_metrics, check_window, reference_metrics, sway_metrics
from ..planning.reference import PlanReference
from ..simulation.simulate import simulate_batch

@dataclass
class CaseSpec:
    """What a case compares and how it is evaluated."""

    scenario: str
    shaped: tuple = ()                    # (shaper, profile) pairs
    tpbvp: tuple = ()                     # (label, robust?, options) triples
    sensitivity: tuple = ("", 1.0, 1.0)   # (parameter, low factor, high factor)
    bars: dict = field(default_factory=dict)  # parameter -> relative perturbation
    points: int = 11
    paper: str = ""                       # key of PAPER (default: the case's name)
    model_options: dict = field(default_factory=dict)       # over both models' options
    evaluation_options: dict = field(default_factory=dict)  # over the evaluation model's
    note: str = ""                        # what the case changes, for the tables


SHAPED = (("NZV", "harmonic"), ("NZV", "poly5"), ("ZVD", "harmonic"), ("ZVD", "poly5"))
TPBVP_2023 = (("TPBVP, beta=0", True, {"beta": 0.0}), ("TPBVP, beta=20", True, {"beta": 20.0}),
              ("TPBVP, beta=50", True, {"beta": 50.0}))
CASES = {
    "crane": CaseSpec("crane", SHAPED, TPBVP_2023, ("L1", 0.75, 1.25),
                      {"m1": 0.1, "m2": 0.1, "L1": 0.1, "L2": 0.1}),
    "beam": CaseSpec("beam", SHAPED, TPBVP_2023, ("m_p", 0.5, 1.5),
                     {"L": 0.05, "m_p": 0.1, "E": 0.1}),
    "joint": CaseSpec("joint", (), (("nominal", False, {}),
                                    ("nominal bounded", False, {"u_max": 2.5}),
                                    ("robust", True, {}),
                                    ("robust bounded", True, {"u_max": 2.5})),
                      ("k", 0.3, 1.7), {"J1": 0.1, "J2": 0.1, "k": 0.1}, points=15),
}
# the readings that reproduce the paper's tables (docs/reproduction.md), as variants:
# the crane with the TPBVP rows solved smooth (reference zero at both ends) with a jerk
# weight smooth_time^2, smooth_time = 0.28 s fitted to the paper's rows
CASES["crane-paper"] = replace(
    CASES["crane"], paper="crane",
    tpbvp=tuple((label, robust, {**opts, "smooth": True, "smooth_time": 0.28})
                for label, robust, opts in TPBVP_2023),
    note="TPBVP rows smooth (v = 0 at both ends) with the jerk weight smooth_time^2, "
         "smooth_time = 0.28 s fitted to the paper's rows")
# the beam with the paper's reduced forcing c = M_ff J_f, planned and evaluated on one
# element (models/beam.py): the form that reproduces Table 4's transient sway
CASES["beam-paper"] = replace(
    CASES["beam"], paper="beam", model_options={"forcing": "clamped"},
    evaluation_options={"elements": 1},
    note="the paper's reduced forcing c = M_ff J_f (models/beam.py), planned and "
         "evaluated on one element")


@dataclass
class Evaluated:
    """One profile evaluated: its reference, metrics and simulated outputs."""

    label: str
    ref: object
    kind: str                       # "shaper" or "tpbvp"
    metrics: dict
    t: np.ndarray
    outputs: dict                   # name -> (N, T) arrays over the parameter sets
    delay: float | None = None


class Comparison:
    """Builds and evaluates every profile of a case (``run``), then tables and rows."""

    def __init__(self, case: str, planner=None, dt: float = 5e-4, points: int | None = None,
                 rtol: float = 1e-10):
        if case not in CASES:
            raise InputError("case", f"unknown case {case!r}; known: {', '.join(CASES)}")
        self.case, self.spec = case, CASES[case]
        self.sc = load_scenario(self.spec.scenario)
        if self.spec.model_options or self.spec.evaluation_options:
            sc = self.sc
            self.sc = replace(sc, model_options={**sc.model_options, **self.spec.model_options},
                              evaluation_options={**(sc.evaluation_options or {}),
                                                  **self.spec.model_options,
                                                  **self.spec.evaluation_options})
        self.paper_key = self.spec.paper or case
        self.plant = self.sc.plant()
        self.eval_plant = self.sc.evaluation_plant()
        self.p0 = self.plant.parameter_vector(self.sc.parameters)
        self.modes = linearised_modes(self.plant, self.p0)
        self.window = check_window(self.sc.residual_window, self.modes)
        self.dt, self.rtol = dt, rtol
        self.points = points or self.spec.points
        if self.points < 2:
            raise InputError("points", f"at least 2 sensitivity points, got {self.points}")
        self.planner = planner
        self.results: list[Evaluated] = []
        self._parameter_sets()

    # ------------------------------------------------------------------ parameter sets
    def _parameter_sets(self):
        """Rows of parameter values: nominal, perturbed, sensitivity grid, -/+ bars."""
        names = self.plant.parameter_names
        base = dict(self.plant.parameter_dict(self.p0))
        sets, tags = [self.p0.copy()], [("nominal", None)]
        pert = dict(base)
        for k, f in self.sc.perturbation.items():
            pert[k] = base[k] * f
        sets.append(self.plant.parameter_vector(pert))
        tags.append(("perturbed", None))
        name, lo, hi = self.spec.sensitivity
        self.sens_param = name
        self.sens_values = base[name] * np.linspace(lo, hi, self.points)
        for v in self.sens_values:
            sets.append(self.plant.parameter_vector({**base, name: v}))
            tags.append(("sensitivity", v))
        self.bar_labels = []
        for k, rel in self.spec.bars.items():
            for sign in (-1, 1):
                sets.append(self.plant.parameter_vector({**base, k: base[k] * (1 + sign * rel)}))
                lab = f"{k} {'-' if sign < 0 else '+'}{rel * 100:g}%"
                tags.append(("bar", lab))
                self.bar_labels.append(lab)
        self.P = np.array(sets)
        self.tags = tags
        assert all(len(s) == len(names) for s in sets)

    def _index(self, kind):
        return [i for i, (k, _) in enumerate(self.tags) if k == kind]

    # ------------------------------------------------------------------ profiles
    def profiles(self):
        """(label, reference, kind, delay) of every profile of the case."""
        sc, out = self.sc, []
        D = sc.goal - sc.start
        for sh, kind in self.spec.shaped:
            ref = shaped_profile(kind, sh, self.modes, D, sc.duration, sc.sample_period)
            out.append((ref.name, ref, "shaper", ref.delay))
        if self.spec.tpbvp:
            from ..planning.planner import Planner
            planner = self.planner or Planner()
            for label, robust, opts in self.spec.tpbvp:
                rob = sc.robust if robust else ()
                plan = planner.plan(self.plant, sc.parameters, start=sc.start, goal=sc.goal,
                                    duration=sc.duration_for(rob), robust=rob,
                                    gamma=sc.gamma, cost_form=sc.cost_form,
                                    **{"beta": sc.beta, **opts})
                if not plan.success:
                    raise PlanningError(f"{self.case}, {label}: {plan.message}")
                out.append((label, PlanReference(plan, label), "tpbvp", None))
        return out

    # ------------------------------------------------------------------ evaluation
    def _outputs(self, X):
        """What the batch keeps: every sway measure, the actual input, the energy."""
        plant, P = self.eval_plant, self.P.T[:, :, None]
        Xs = X.transpose(1, 0, 2)  # (n, N, T)
        rows = [plant.sway_numeric(Xs, name, P, self.p0[:, None, None]) for name in plant.sways]
        rows.append(Xs[plant.input_index] if plant.input_index is not None
                    else np.full(Xs.shape[1:], np.nan))
        energy = getattr(plant, "energy", None)
        rows.append(energy(Xs, P) if energy else np.full(Xs.shape[1:], np.nan))
        return np.stack(rows, axis=1)

    def evaluate(self, label, ref, kind, delay=None) -> Evaluated:
        sc, plant = self.sc, self.eval_plant
        x0 = plant.rest_state(sc.start, self.p0)
        t, Y = simulate_batch(plant, self.P, ref, ref.duration,
                              t_end=ref.duration + self.window, x0=x0, dt=self.dt,
                              breakpoints=ref.breakpoints, rtol=self.rtol,
                              atol=1e-12 * max(1.0, abs(sc.goal - sc.start)),
                              outputs=self._outputs)
        names = list(plant.sways)
        outputs = {name: Y[:, i] for i, name in enumerate(names)}
        outputs["input"], outputs["energy"] = Y[:, len(names)], Y[:, len(names) + 1]
        m = reference_metrics(ref)
        v = ref.accel(t)
        if plant.input_index is not None:
            tau = self.p0[plant.parameter_names.index("tau")]
            m.update(actual_input_metrics(t, outputs["input"][0], v, tau, ref.duration))
        return Evaluated(label, ref, kind, m, t, outputs, delay)

    def run(self, progress=None):
        t0 = time.perf_counter()
        self.results = []
        for label, ref, kind, delay in self.profiles():
            self.results.append(self.evaluate(label, ref, kind, delay))
            if progress:
                progress(label)
        self.elapsed_s = time.perf_counter() - t0
        return self

    # ------------------------------------------------------------------ figures of merit
    def sway_figures(self, ev: Evaluated, name: str, index: int) -> dict:
        return sway_metrics(ev.t, ev.outputs[name][index], ev.ref.duration, self.window)

    def residual_energy(self, ev: Evaluated, index: int) -> float:
        """E = T + U at tf of the parameter set ``index`` (conserved after tf)."""
        i = int(np.searchsorted(ev.t, ev.ref.duration - 1e-12))
        return float(ev.outputs["energy"][index, i])

    def measures(self):
        """The sway measures reported: both for the crane, the single one otherwise."""
        return list(self.eval_plant.sways)

    def rows(self) -> list[dict]:
        """One row per profile and sway measure (the JSON of ``compare --json``)."""
        out = []
        pert = ", ".join(f"{k} x {v:g}" for k, v in self.sc.perturbation.items())
        for ev in self.results:
            for name in self.measures():
                nom = self.sway_figures(ev, name, 0)
                per = self.sway_figures(ev, name, 1)
                unit = self.eval_plant.sways[name].unit
                mm = (lambda x: x * 1e3) if unit == "m" else (lambda x: None)
                metric = name if name in ("paper", "physical") else "physical"
                row = {"profile": ev.label, "metric": metric, "sway": name, "sway_unit": unit,
                       "v_max": ev.metrics["v_max"], "v_rms": ev.metrics["v_rms"],
                       "jerk_max": ev.metrics["jerk_max"], "jerk_rms": ev.metrics["jerk_rms"],
                       "v_rms_conv": ev.metrics.get("v_rms_conv"),
                       "jerk_rms_conv": ev.metrics.get("jerk_rms_conv"),
                       "a_max": ev.metrics.get("a_max"), "a_rms": ev.metrics.get("a_rms"),
                       "a_jerk_max": ev.metrics.get("a_jerk_max"),
                       "a_jerk_rms": ev.metrics.get("a_jerk_rms"),
                       "transient_peak_mm": mm(nom["transient_peak"]),
                       "transient_rms_mm": mm(nom["transient_rms"]),
                       "residual_peak_mm": mm(nom["residual_peak"]),
                       "residual_peak_perturbed_mm": mm(per["residual_peak"]),
                       "transient_peak": nom["transient_peak"],
                       "transient_rms": nom["transient_rms"],
                       "residual_peak": nom["residual_peak"],
                       "residual_peak_perturbed": per["residual_peak"],
                       "residual_p2p_perturbed": per["residual_p2p"],
                       "perturbation": pert, "duration_s": ev.ref.duration,
                       "residual_window_s": self.window, "shaper_delay_s": ev.delay}
                if self.case == "joint":
                    row["residual_energy"] = self.residual_energy(ev, 0)
                    row["residual_energy_perturbed"] = self.residual_energy(ev, 1)
                out.append(row)
        return out

    def sensitivity(self, ev: Evaluated, name: str):
        """(values, transient peaks, residual peaks, residual energies) over the sweep."""
        idx = self._index("sensitivity")
        fig = [self.sway_figures(ev, name, i) for i in idx]
        return (self.sens_values, np.array([f["transient_peak"] for f in fig]),
                np.array([f["residual_peak"] for f in fig]),
                np.array([self.residual_energy(ev, i) for i in idx]))

    def bars(self, ev: Evaluated, name: str):
        """(labels, transient peaks, residual peaks) of the -/+ perturbations."""
        idx = self._index("bar")
        fig = [self.sway_figures(ev, name, i) for i in idx]
        return (self.bar_labels, np.array([f["transient_peak"] for f in fig]),
                np.array([f["residual_peak"] for f in fig]))

    # ------------------------------------------------------------------ markdown
    def markdown(self) -> str:
        from .tables import comparison_tables
        return comparison_tables(self)

