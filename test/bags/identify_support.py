"""Bags of a plant whose parameters are set (the crane, and any scenario's plant:
``record_plant``), recorded offline: the planner's plan
sampled as the service samples it (10 ms points), executed by the real ``PlantSimulator``
(1 ms steps, what plant_node runs) on the plant's parameters, its Sway and JointState
published at 100 Hz of simulation time as plant_node publishes them, a MoveSummary after
each move's residual window, written with the rosbags Writer (the recorder's typestore)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from robust_traj.bags.typestore import make_typestore
from robust_traj.models import make_plant
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.simulation.plant_simulator import PlantSimulator
from robust_traj.trajectory.sampling import sample_plan

TS = make_typestore()
SWAY_T, SUMMARY_T, JS_T = ("robust_traj_interfaces/msg/Sway",
                           "robust_traj_interfaces/msg/MoveSummary", "sensor_msgs/msg/JointState")
BASE_NS = 1_700_000_000 * 10**9
PUBLISH_EVERY = 10  # 1 ms steps: 100 Hz


@lru_cache(maxsize=16)
def scenario_plan(scenario: str, robust: tuple = ()):
    """The scenario's plan robust to ``robust`` (``()``: nominal), on its model."""
    sc = load_scenario(scenario)
    plant = sc.plant()
    plan = Planner().plan(plant, sc.parameters, start=sc.start, goal=sc.goal,
                          duration=sc.duration_for(robust), robust=robust,
                          **({"input_weights": sc.input_weights}
                             if getattr(sc, "input_weights", None) else {}))
    assert plan.success, plan.message
    return sc, plant, plan


def crane_plan(robust: tuple = ()):
    return scenario_plan("crane", tuple(robust))


def _stamp(ns):
    return TS.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(ns):
    return TS.types["std_msgs/msg/Header"](stamp=_stamp(ns), frame_id="")


def _summary(end_ns, plan_id, duration, window, figures, params, plant="crane",
             sway="physical", unit="m"):
    f = figures[sway]
    msg = TS.types[SUMMARY_T](
        header=_header(end_ns), plan_id=plan_id, execution_id=f"exec-{plan_id}",
        trajectory_stamp=_stamp(0), status="done", status_code=0, message="", plant=plant,
        parameter_names=list(params), parameter_values=np.array(list(params.values()), float),
        sway_name=sway, sway_unit=unit, start_time=0.0, duration=duration,
        residual_window=window, transient_peak_sway=f.transient_peak,
        transient_rms_sway=f.transient_rms, residual_peak_sway=f.residual_peak,
        has_prediction=False, predicted_peak_sway=0.0, predicted_residual_sway=0.0,
        predicted_worst_residual_sway=0.0)
    return TS.serialize_cdr(msg, SUMMARY_T)


def record_crane(path, factors: dict, moves=((),), storage="mcap", summary=True,
                 noise: float = 0.0, seed: int = 0, window=None, values=None,
                 model_options=None):
    """A bag at ``path`` of the crane with parameters ``nominal * factors`` (and
    ``values`` over them) executing the plans robust to each tuple of ``moves`` (``()``:
    nominal; planned on the crane scenario's model) one after another, each from rest at
    the start (a reset between), 0.5 s at rest before each; ``noise``: white noise of this
    standard deviation (m) added to the published sway; ``model_options``: the executing
    plant's (e.g. ``{"damping": True}``)."""
    return record_plant(path, "crane", factors, moves, storage, summary, noise, seed, window,
                        values, model_options)


def record_plant(path, scenario: str, factors: dict, moves=((),), storage="mcap",
                 summary=True, noise: float = 0.0, seed: int = 0, window=None, values=None,
                 model_options=None):
    """``record_crane`` for the plant of any scenario (the beam, the joint, the hoist):
    its plans, its parameters times ``factors``, its sway measures and units."""
    sc, plant, _ = scenario_plan(scenario)
    params = {k: sc.parameters[k] * factors.get(k, 1.0) for k in sc.parameters}
    params.update(values or {})
    if model_options:
        plant = make_plant(sc.model, **{**sc.model_options, **model_options})
    pv = plant.parameter_vector(params)
    window = sc.residual_window if window is None else window
    rng = np.random.default_rng(seed)
    names = [n for n, _, _ in plant.coordinates()]
    units = [plant.sways[n].unit for n in plant.sways]
    cost = plant.cost_sway
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9, storage_plugin=plugin) as w:
        c_sway = w.add_connection("/sway", SWAY_T, typestore=TS)
        c_js = w.add_connection("/joint_states", JS_T, typestore=TS)
        c_sum = w.add_connection("/move_summary", SUMMARY_T, typestore=TS) if summary else None
        t_ns = BASE_NS
        for k, robust in enumerate(moves):
            _, _, plan = scenario_plan(scenario, tuple(robust))
            sim = PlantSimulator(plant, pv, window, initial_position=sc.start)
            steps = 0

            def publish(sim=sim):
                ns = t_ns + int(round(sim.t * 1e9))
                s = sim.sways()
                noisy = {n: v + (noise * rng.standard_normal() if noise else 0.0)
                         for n, v in s.items()}
                msg = TS.types[SWAY_T](header=_header(ns), names=list(noisy),
                                       values=np.array(list(noisy.values())), units=units,
                                       actuated_position=float(np.ravel(sim.position)[0]))
                w.write(c_sway, ns + 1000, TS.serialize_cdr(msg, SWAY_T))
                js = TS.types[JS_T](header=_header(ns), name=names,
                                    position=np.array([sim.x[i] for _, i, _ in
                                                       plant.coordinates()]),
                                    velocity=np.array([sim.x[j] for _, _, j in
                                                       plant.coordinates()]),
                                    effort=np.array([], float))
                w.write(c_js, ns + 2000, TS.serialize_cdr(js, JS_T))
            for _ in range(500):  # 0.5 s at rest
                if steps % PUBLISH_EVERY == 0:
                    publish()
                sim.step()
                steps += 1
            sim.submit(sample_plan(plant, plan, 0.01), plan_id=f"plan-{k + 1}")
            done = []
            while not done:
                if steps % PUBLISH_EVERY == 0:
                    publish()
                done = sim.step()
                steps += 1
            if summary:
                end_ns = t_ns + int(round(sim.t * 1e9))
                w.write(c_sum, end_ns + 3000, _summary(
                    end_ns, f"plan-{k + 1}", plan.duration, window, done[0].figures, params,
                    plant.name, cost, plant.sways[cost].unit))
            t_ns += int(round(sim.t * 1e9)) + 10**9
    return path
