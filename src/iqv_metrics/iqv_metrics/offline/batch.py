"""The campaigns' batch kernel: many runs compiled with numba, metrics on the fly.

Each batched run is the offline engine's run of the same scenario (``engine.run``,
then ``compute_metrics`` and ``limit_report``), step for step and bit for bit, in
either coupling. ``sampled`` (``engine._run_sampled``): the reference at t_k, the
controller's digital sample, the plant's wrench (clipped when ``plant_saturation``),
one Bogacki-Shampine step with the wrench held, the divergence check.
``continuous`` (``engine._run_continuous``): plant and controller states in one
Bogacki-Shampine step, the controller's output (and with it the reference and the
plant's wrench) evaluated at every stage, the held heading of the reference carried
through the stages as the engine's ``ReferenceGenerator`` carries it; the first
stage reuses the sample's evaluation (the same inputs give the same numbers).
Instead of logging the series the kernel keeps the trapezoids of the metric
integrands, the peaks and the times above the limits, so a run needs no series.

Runs of one batch that have the same sinusoidal disturbance and time grid (most
campaigns: the paper's (65)-(67) under varied W, plant, gains or start pose) share a
table of f_E at every rk3 stage (``force_groups``, ``batch_loop.fill_forces``),
filled once by the same ``sinusoid`` calls at the same times, so its values are the
ones each run would compute; the 18 sin/cos a step needs for it (~40 % of a step)
are then paid once per batch. A lone disturbance is evaluated in its run. Runs with the
same trajectory, time grid (dt, steps, control period, coupling) and start heading (the
heading held where the path stops) likewise share a table of the reference at every
sample and, in the continuous coupling, every rk3 stage (``reference_groups``,
``batch_loop.fill_reference``): the path's sin/cos, eq. (16)'s atan2, sqrt and divisions,
with the held heading carried through the same calls in the same order.

One home per formula. The loop below holds only the sequencing; every equation is
an ``@scalar`` function of the package that owns it (iqv_vessel_sim.scalar):
``plant_derivative`` and ``state_sane`` (plant), ``bs3_update`` and the nodes
``BS3_C2``/``BS3_C3`` (integrators), ``sinusoid`` (disturbances), the analytic
paths (``ANALYTIC_PATHS``) and ``reference_values`` (trajectory), ``iqv_sampled`` and
``cl_sampled``, and for the continuous coupling ``iqv_errors``, ``iqv_law``, ``saturate``,
``iqv_state_derivative``, ``iqv_initial_states``, ``cl_law``, ``cl_state_derivative``
(controllers), ``sensed_velocity_values`` (factory),
``clamp_wrench``/``kinetic_energy_of`` (model), ``water_relative_velocity`` (current),
``metric_integrands``, ``trapezoid_increment``, ``finish_metrics`` and ``time_above_increment``
(metrics). The nodes and the engine call those same functions as plain Python. The packed rows
are declared once, block by block, in ``layout`` (offsets summed from the records' widths);
``pack`` writes each block by its name and the loop reads the same offsets. On first use
this module registers every ``@scalar`` function with
``numba.extending.register_jitable`` and compiles the loop (``cache=True``, in a
cache directory keyed by a hash of the source files, because numba's own cache does
not notice edits to called functions in other files). Without numba, or with
``IQV_BATCH_KERNEL=off``, ``unsupported`` names the reason and campaigns use the
engine; an unwritable cache directory only costs the compile time.

What the kernel covers (``unsupported`` says why a scenario is left to the engine):
both couplings, the rk3 integrator, both controllers with every option, plant
saturation, anti-windup, currents, ground or water velocity, constant and
sinusoidal disturbances (up to MAX_TERMS terms per axis), the analytic
trajectories (linear, cycloid, circle, figure-eight), ``metrics.after`` (the metrics'
own pairwise plan from the first sample at or after that time; the limit report stays
the whole run's). Not: the euler/rk4
integrators, waypoint paths, plant_thrusters (allocation and thruster lag), ``metrics.mean: sample``,
the actuators' dead zone in the continuous coupling.

The loop's imperfections of the sampled coupling (``sensors``, ``control_period``, ``actuators``) run as
in the engine: the measurement of the same ``@scalar`` functions (``iqv_vessel_sim.sim.sensors``: the
counter-based noise, the Gauss-Markov drift, ``sample_dropped``), the true state of the last L + 1 steps
in a ring, the controller every m plant steps with its command held, the metrics summed at the
controller's samples from the pose errors of the true pose.
"""

from __future__ import annotations

import collections
import contextlib
import fcntl
import hashlib
import math
import os
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_controller.cl import ClController
from iqv_controller.iqv import IqvController
from iqv_metrics.offline import layout as L
from iqv_metrics.scenario import Scenario
from iqv_trajectory.trajectories import ANALYTIC_PATHS
from iqv_vessel_sim.sim.disturbances import BodyDisturbance


def disabled_reason() -> str | None:
    """Why the kernel cannot run at all here (None: it can)."""
    if os.environ.get("IQV_BATCH_KERNEL", "").lower() in ("off", "0", "false", "no"):
        return "IQV_BATCH_KERNEL=off"
    if _FAILED:
        return _FAILED[0]
    try:
        import numba  # noqa: F401
    except ImportError:
        return "numba is not installed"
    return None


def _path_code(trajectory: Any) -> int | None:
    for code, (cls, _) in ANALYTIC_PATHS.items():
        if type(trajectory) is cls:
            return code
    return None


def unsupported(scenario: Scenario) -> str | None:
    """Why the kernel does not run this scenario (None: it does, equal to the engine)."""
    reason = disabled_reason()
    if reason:
        return reason
    if scenario.integrator != "rk3":
        return f"integrator {scenario.integrator} (the kernel has rk3 only)"
    if scenario.plant_thrusters is not None:
        return "plant_thrusters (the kernel drives the hull with the wrench box only)"
    if scenario.coupling == "continuous" and scenario.deadband != (0.0, 0.0):
        return "actuators dead zone in the continuous coupling (the kernel clips the stages' wrench only)"
    if scenario.metrics_mean != "trapezoid":
        return f"metrics.mean: {scenario.metrics_mean} (the kernel sums trapezoids while the run goes)"
    if scenario.metrics_after > 0.0:
        samples = np.arange(0, scenario.steps + 1, scenario.control_steps) * scenario.dt  # the engine's t_k
        if np.count_nonzero(samples >= samples[0] + scenario.metrics_after) < 2:
            return f"metrics.after: {scenario.metrics_after:g} s leaves fewer than two samples (the engine says so)"
    if _path_code(scenario.trajectory) is None:
        return f"trajectory {type(scenario.trajectory).__name__} (the kernel has the analytic paths only)"
    d: BodyDisturbance = scenario.disturbance
    if max(len(d.f_u.terms), len(d.f_v.terms), len(d.f_r.terms)) > L.MAX_TERMS:
        return f"disturbance with more than {L.MAX_TERMS} terms per axis"
    return None


@dataclass
class PackedBatch:
    floats: NDArray[np.float64]  # (n, L.N_FLOAT)
    ints: NDArray[np.int64]  # (n, L.N_INT)
    terms: NDArray[np.float64]  # (n, 3, L.MAX_TERMS, 4): amplitude, omega, phase, is_sin


def pack(scenarios: Sequence[Scenario]) -> PackedBatch:
    """The kernel's arrays for scenarios that ``unsupported`` accepts (ValueError otherwise)."""
    n = len(scenarios)
    fl = np.zeros((n, L.N_FLOAT))
    it = np.zeros((n, L.N_INT), dtype=np.int64)
    terms = np.zeros((n, 3, L.MAX_TERMS, 4))
    # one controller (and its kernel arguments) per design vessel and controller spec of the batch: the
    # runs of a campaign's cell share both (objects the scenarios hold while this runs), and building
    # the controller was half of a run's packing
    controllers: dict[tuple[int, int], tuple[Any, dict[str, Any]]] = {}
    for i, sc in enumerate(scenarios):
        reason = unsupported(sc)
        if reason:
            raise ValueError(f"batch kernel: scenario {sc.name}: {reason}")
        if i and _only_the_plant_differs(sc, scenarios[i - 1]):  # a campaign cell's next run: its plant
            fl[i], it[i], terms[i] = fl[i - 1], it[i - 1], terms[i - 1]
            L.FLOATS.put(fl[i], L.F_PLANT, sc.vessel.packed)
            continue
        key = (id(sc.design_vessel), id(sc.controller))
        built = controllers.get(key)
        if built is None:
            ctrl = sc.make_controller()
            built = controllers[key] = (ctrl, ctrl.kernel_arguments())
        _pack_run(sc, built[0], built[1], fl[i], it[i])
        d = sc.disturbance
        L.FLOATS.put(fl[i], L.F_BIAS, (d.f_u.bias, d.f_v.bias, d.f_r.bias))
        L.INTS.put(it[i], L.I_TERMS, (len(d.f_u.terms), len(d.f_v.terms), len(d.f_r.terms)))
        for a, axis in enumerate((d.f_u, d.f_v, d.f_r)):
            for j, term in enumerate(axis.terms):
                terms[i, a, j] = (term.amplitude, term.omega, term.phase, 1.0 if term.function == "sin" else 0.0)
    return PackedBatch(fl, it, terms)


#: the fields of a Scenario its packed row reads nothing of (name, manifest) or only the plant's values and
#: limits of (vessel; model_vessel through design_vessel): ``_only_the_plant_differs`` compares the rest
_ROW_FIELDS = tuple(f.name for f in fields(Scenario) if f.name not in ("name", "raw", "vessel", "model_vessel"))


def _only_the_plant_differs(sc: Scenario, prev: Scenario) -> bool:
    """Whether ``sc``'s packed row is ``prev``'s with ``sc``'s plant values (L.F_PLANT): every other field
    the same object (the runs of a campaign's cell share them), the same design vessel (the controller's
    model) and the same limits (``_pack_run`` reads the plant's values and limits alone)."""
    if sc.design_vessel is not prev.design_vessel or sc.vessel.limits is not prev.vessel.limits:
        return False
    return all(getattr(sc, name) is getattr(prev, name) for name in _ROW_FIELDS)


def _pack_run(sc: Scenario, ctrl: Any, args: dict[str, Any], f: NDArray[np.float64], k: NDArray[np.int64]) -> None:
    """One run's plant, controller (``args``: its kernel_arguments), path, limits and start into its rows,
    each block by its name (layout)."""
    F, I = L.FLOATS, L.INTS
    lim = sc.vessel.limits
    path = _path_code(sc.trajectory)
    if path is None:  # pragma: no cover - unsupported() refused it
        raise ValueError(f"batch kernel: trajectory {type(sc.trajectory).__name__}")
    F.put(f, L.F_PLANT, sc.vessel.packed)
    F.put(f, L.F_NOMINAL, args["P"])
    F.put(f, L.F_GAINS, args["G"])
    F.put(f, L.F_PATH, sc.trajectory.path_parameters())  # type: ignore[attr-defined]
    F.put(f, L.F_ENVELOPE, args["E"])
    F.put(f, L.F_START, tuple(sc.start_pose) + tuple(sc.start_velocity))
    floats = {
        L.F_TAU_U_PLANT: lim.tau_u_max,
        L.F_TAU_R_PLANT: lim.tau_r_max,
        L.F_U_MAX: lim.u_max,
        L.F_V_MAX: lim.v_max,
        L.F_TAU_U_MAX: lim.tau_u_max,
        L.F_TAU_R_MAX: lim.tau_r_max,
        L.F_VX: sc.current.V_x,
        L.F_VY: sc.current.V_y,
        L.F_DT: sc.dt,
    }
    ints = {
        L.I_LIMITS: args["has_limits"],
        L.I_PLANT_SAT: sc.plant_saturation,
        L.I_PATH: path,
        L.I_STEPS: sc.steps,
        L.I_WATER: ctrl.measured_velocity == "water",
        L.I_COUPLING: L.COUPLING_CONTINUOUS if sc.coupling == "continuous" else L.COUPLING_SAMPLED,
    }
    if isinstance(ctrl, IqvController):
        ints[L.I_CTRL] = L.CTRL_IQV
        ints.update({L.I_MODE: args["mode"], L.I_ACT_FIRST: args["act_first"], L.I_ZERO_INIT: args["zero_init"]})
        ints[L.I_DEGREES] = args["degrees"]
        floats.update({L.F_Y23: args["Y23"], L.F_N1: args["N1"], L.F_N3: args["N3"], L.F_W_RATIO: args["w_ratio"]})
    elif isinstance(ctrl, ClController):
        ints[L.I_CTRL] = L.CTRL_CL
        floats.update({L.F_N3: args["N3"], L.F_L_E: args["l_e"]})
    else:  # pragma: no cover - the factory makes only these two
        raise ValueError(f"batch kernel: controller {type(ctrl).__name__}")
    F.put_values(f, floats)
    I.put_values(k, ints)
    _pack_loop(sc, f, k)


def _pack_loop(sc: Scenario, f: NDArray[np.float64], k: NDArray[np.int64]) -> None:
    """The loop's imperfections of one run into its rows (layout: L.F_SENSORS, L.F_DEADBAND, L.I_SENSING..)."""
    L.INTS.put(k, L.I_CTRL_STEPS, sc.control_steps)
    L.FLOATS.put(f, L.F_DEADBAND, sc.deadband)
    L.FLOATS.put(f, L.F_AFTER, sc.metrics_after)
    sp = sc.sensors
    if sp is None:
        return
    L.INTS.put(k, L.I_SENSING, 1)
    L.INTS.put(k, L.I_SEED, sp.seed)
    L.INTS.put(k, L.I_LATENCY, sp.latency_steps)
    L.FLOATS.put(f, L.F_SENSORS, L.SensorValues(*(getattr(sp, name) for name in L.SensorValues._fields)))


# --- compilation ----------------------------------------------------------------------------
#: numba options of the loop and of every shared function it calls. error_model="numpy": a float
#: division is the bare IEEE division, without numba's zero test that raises like Python; every
#: divisor in these equations is a validated non-zero model parameter, gain or span, and a NaN or
#: infinity that reaches the state is a diverged run. No fastmath: the engine's operations and
#: their order are kept, so the numbers are its numbers.
JIT_OPTIONS: dict[str, Any] = {"error_model": "numpy"}
_KERNELS: dict[str, Any] = {}
_FAILED: list[str] = []  # why the compilation failed in this process (then the engine runs everything)
#: the last compilation in this process: its seconds, whether a cache was used ("cached") and whether
#: the kernel came from it ("loaded", else it was compiled)
COMPILE_INFO: dict[str, float] = {}


def _source_hash() -> str:
    """The name of the kernel's cache directory: a hash of the loop's source files and where they are.

    numba keys its cache entries by the source file's directory, so the same sources at two paths (the
    checkout's src/ and its install space) compile to two entries; with the paths in the hash each has a
    directory of its own, and a directory that holds an entry holds this process's (run._kernel_cached)."""
    from iqv_vessel_sim.scalar import SCALAR_FUNCTIONS

    ours = {__file__, str(Path(__file__).with_name("batch_loop.py")), str(Path(__file__).with_name("layout.py"))}
    files = sorted({fn.__code__.co_filename for fn in SCALAR_FUNCTIONS} | ours)
    h = hashlib.sha256()
    for name in files:
        h.update(str(Path(name).resolve()).encode())
        h.update(Path(name).read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path | None:
    """Where the compiled kernel is cached (None: IQV_KERNEL_CACHE=off, or not writable)."""
    if os.environ.get("IQV_KERNEL_CACHE", "").lower() in ("off", "0", "false", "no"):
        return None
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "iqv_kernel"
    )
    path = Path(base) / _source_hash()
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".probe"
        probe.write_text("", encoding="utf-8")
        probe.unlink()
    except OSError:
        return None
    return path


@contextlib.contextmanager
def _one_compiler_at_a_time(where: Path | None) -> Iterator[None]:
    """Hold the cache directory's lock while the kernel is compiled or loaded: of processes that start at
    once on an empty cache (a test run's workers, two campaigns), one compiles and the others wait and load
    what it wrote, instead of each compiling the same kernel (~1 min of CPU) on the same cores."""
    if where is None:
        yield
        return
    with open(where / ".compiling", "a", encoding="utf-8") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        yield


#: the threads of one process (an in-process cluster's workers) compile or load the kernel once, one at a time
_COMPILE_LOCK = threading.Lock()


#: the module whose import numba's BLAS check makes (numba.np.linalg.ensure_blas, at its first compile or
#: load): it imports scipy.linalg, 0.3 s of each process's start, for np.dot and the linear algebra the
#: kernel does not use
_NUMBA_BLAS_PROBE = "scipy.linalg.cython_blas"


@contextlib.contextmanager
def _no_blas_probe() -> Iterator[None]:
    """numba's BLAS check answered "none" (its ImportError path) while the kernel is compiled or loaded.

    The kernel calls no BLAS; numba then falls back to its own loops for np.dot in this process. Nothing
    changes when numba has made the check already or scipy.linalg is loaded. The entry is removed after,
    so that an ``import scipy.linalg`` later in the process works as ever."""
    import sys

    if "numba.np.arraymath" in sys.modules or _NUMBA_BLAS_PROBE in sys.modules:
        yield
        return
    sys.modules[_NUMBA_BLAS_PROBE] = None  # type: ignore[assignment]  # import raises ModuleNotFoundError
    try:
        yield
    finally:
        if sys.modules.get(_NUMBA_BLAS_PROBE, 0) is None:
            del sys.modules[_NUMBA_BLAS_PROBE]


def _compile() -> dict[str, Any]:
    if _KERNELS:
        return _KERNELS
    with _COMPILE_LOCK:
        if _KERNELS:  # another thread did it while this one waited
            return _KERNELS
        reason = disabled_reason()
        if reason:
            raise RuntimeError(f"batch kernel: {reason}")
        try:
            return _compile_now()
        except Exception as exc:
            # remembered: this process leaves every later run to the engine instead of compiling again
            _FAILED.append(f"the kernel did not compile ({type(exc).__name__}: {str(exc).splitlines()[0][:200]})")
            raise


def _compile_now() -> dict[str, Any]:
    import numba
    from numba.extending import register_jitable

    from iqv_controller.iqv import iqv_errors_at, iqv_law, iqv_sampled_at
    from iqv_metrics.offline import batch_loop as loop  # imports every module the loop calls
    from iqv_vessel_sim.scalar import SCALAR_FUNCTIONS
    from iqv_vessel_sim.sim.plant import plant_rates

    # Inlined into the loop: the plant's derivative (three calls a step, each passing the 18-float model;
    # 4-14 % more vessel-steps per CPU second against the bench's reference kernel), the IQV sample (its
    # records in, three tuples out: 0.65-0.66 -> 0.80-0.83 of the reference), and the errors and the law
    # it called (18 arguments each, the errors' 11-tuple back through memory: 0.75-0.79 -> 0.83-0.85, a
    # cold compile 43 -> 63 s of CPU; docs/performance.md). The loop calls their forms that take the
    # heading's cosine and sine (``_at``), one sincos for the errors and the plant's first stage. The rest
    # stay calls: pose_error_values_at inlined too gave no gain the pairs resolved for 13 s more compile,
    # and inlining every one took minutes.
    inlined = (plant_rates, iqv_sampled_at, iqv_errors_at, iqv_law)
    for fn in SCALAR_FUNCTIONS:
        register_jitable(inline="always" if fn in inlined else "never", **JIT_OPTIONS)(fn)
    where = cache_dir()
    if where is not None:
        numba.config.CACHE_DIR = str(where)  # type: ignore[attr-defined]
    cache = where is not None

    # the loop's own helpers without a loop of their own are inlined into it by numba (LLVM leaves
    # calls with many tuple arguments as calls: inlined, one run takes ~10 % less time)
    inline = (
        loop._model,
        loop._gains,
        loop._cl_gains,
        loop._sensors,
        loop._envelope,
        loop._derivative,
        loop._path,
        loop._reference,
        loop._stage_reference,
        loop._put,
        loop._sample,
        loop._finish,
        loop._output,
        loop._forces,
        loop._step_forces,
    )
    for fn in (*inline, loop._held_step):
        register_jitable(inline="always", **JIT_OPTIONS)(fn)
    for fn in (loop._force, loop._leaf_full, loop.fill_forces, loop.fill_reference, loop.run_one):
        register_jitable(inline="never", **JIT_OPTIONS)(fn)  # so that run_many's compiled body can call them
    start = time.perf_counter()
    # one entry point for every batch, a single run included (compiling run_one on its own as well
    # doubled the cold compile time, ~14 s -> ~24 s, for no speed: a one-row prange runs inline);
    # without the GIL (nogil), so that threads of one process run batches side by side (a campaign's
    # in-process cluster, thread_unsafe_reason)
    many = numba.njit(cache=cache, parallel=True, nogil=True, **JIT_OPTIONS)(loop.run_many)
    fill = numba.njit(cache=cache, parallel=True, nogil=True, **JIT_OPTIONS)(loop.fill_many)
    # compile (or load) now, on a one-sample dummy run, so that the first real call is pure run time
    dummy = _dummy_batch()
    out = np.empty((1, len(L.OUTPUT_COLUMNS)))
    tables = np.zeros((1, 2, 3, 3))
    refs = np.zeros((1, 2, 3, L.N_REFERENCE))
    zero = np.zeros(1, dtype=np.int64)
    with warnings.catch_warnings(), _one_compiler_at_a_time(where), _no_blas_probe():
        # numba's inliner versions the variables that an inlined function assigns in branches (iqv_law's
        # Gamma, iqv_errors' rates) without entering them in the caller's scope when the function is
        # inlined at more than one site, and its SSA pass then warns of its own IR (a "pedantic check";
        # numba issues 7802 and 9489, Python 3.11). The code is sound: the kernel's rows equal the
        # engine's bit for bit (tests/unit/test_batch.py), so the warning is not passed on to users.
        warnings.simplefilter("ignore", numba.core.errors.NumbaIRAssumptionWarning)
        fill(dummy.floats, dummy.ints, dummy.terms, zero, tables, zero, refs)
        many(dummy.floats, dummy.ints, dummy.terms, zero, tables, zero, refs, out)
    COMPILE_INFO["seconds"] = time.perf_counter() - start
    COMPILE_INFO["cached"] = float(cache)
    stats = getattr(many, "stats", None)  # None under NUMBA_DISABLE_JIT: the loop runs as Python
    COMPILE_INFO["loaded"] = float(stats is not None and sum(stats.cache_hits.values()) > 0)  # not compiled
    _KERNELS.update(many=many, fill=fill)
    return _KERNELS


#: numba's threading layers that take parallel calls from several threads at once (its "workqueue"
#: layer, the fallback without OpenMP or TBB, aborts the process on a concurrent call)
THREAD_SAFE_LAYERS = ("omp", "tbb")


def thread_unsafe_reason() -> str | None:
    """Why threads of this process cannot run batches side by side (None: they can). Compiles (or loads)
    the kernel first: its dummy run starts numba's threading layer, which is then known."""
    warm_up()
    if not _KERNELS:
        return disabled_reason() or "the batch kernel is not available"
    import numba

    if getattr(_KERNELS["many"], "stats", None) is None:  # NUMBA_DISABLE_JIT: the loop runs as Python
        return "the kernel runs as Python (NUMBA_DISABLE_JIT), under the GIL"
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel call has started a layer (cannot happen after the dummy run)
        return "numba's threading layer is not known"
    if layer not in THREAD_SAFE_LAYERS:
        return f"numba's threading layer {layer} does not take calls from several threads"
    return None


def warm_up() -> float:
    """Compile (or load from the cache) the kernel now; the seconds it took (0 when already done)."""
    if _KERNELS:
        return 0.0
    try:
        _compile()
    except Exception:  # recorded by _compile: campaigns then use the engine
        return 0.0
    return COMPILE_INFO["seconds"]


def _dummy_batch() -> PackedBatch:
    fl = np.zeros((1, L.N_FLOAT))
    it = np.zeros((1, L.N_INT), dtype=np.int64)
    for offset in (L.F_PLANT, L.F_NOMINAL):
        L.FLOATS.put(fl[0], offset, (1.0, 1.0, 0.0, 1.0))  # m11, m22, m23, m33
    L.FLOATS.put(fl[0], L.F_GAINS, (1.0,) * L.FLOATS.widths[L.F_GAINS])
    for offset in (L.F_N1, L.F_N3, L.F_L_E, L.F_DT):
        L.FLOATS.put(fl[0], offset, 1.0)
    L.INTS.put(it[0], L.I_STEPS, 1)
    L.INTS.put(it[0], L.I_CTRL_STEPS, 1)
    return PackedBatch(fl, it, np.zeros((1, 3, L.MAX_TERMS, 4)))


#: Most memory (bytes) the shared disturbance tables of one batch may take (each: steps x 9 floats).
FORCE_TABLES_MAX_BYTES = 256 * 2**20
#: Most memory (bytes) the shared reference tables of one batch may take (each: samples x stages x 11 floats).
REFERENCE_TABLES_MAX_BYTES = 256 * 2**20


def _groups(
    keys: Sequence[bytes | None], rows_of: NDArray[np.int64], row_bytes: int, budget: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(group of each row, -1 for none; the first row of each group) of the rows with equal keys (None:
    no table); a key of one row only gets no table, nor do the groups beyond ``budget`` bytes, each
    table taking ``row_bytes`` per row of the longest (one array holds them all)."""
    group = np.full(len(keys), -1, dtype=np.int64)
    members: dict[bytes, list[int]] = {}
    for i, key in enumerate(keys):
        if key is not None:
            members.setdefault(key, []).append(i)
    shared = [rows for rows in members.values() if len(rows) >= 2]
    if shared:
        longest = max(int(rows_of[rows[0]]) for rows in shared)
        shared = shared[: budget // (row_bytes * max(longest, 1))]
    for g, rows in enumerate(shared):
        group[rows] = g
    return group, np.asarray([rows[0] for rows in shared], dtype=np.int64)


def force_groups(batch: PackedBatch) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(group of each row, -1 for none; the first row of each group).

    Rows with the same sinusoidal disturbance (biases, terms) and time grid (dt, steps) share one
    table of f_E at every rk3 stage: the disturbance's sin/cos calls, ~40 % of a step, are then made
    once per batch instead of once per run, with the same arguments, so the values are the same.
    A disturbance of one run only, or one without sinusoids, gets no table."""
    return _force_grouping(batch)[1:]


def _force_grouping(batch: PackedBatch) -> tuple[list[bytes | None], NDArray[np.int64], NDArray[np.int64]]:
    """(each row's key, the group of each row, the first row of each group): force_groups with the keys."""
    keys = _force_keys(batch)
    return (keys, *_groups(keys, batch.ints[:, L.I_STEPS], 72, FORCE_TABLES_MAX_BYTES))


def _force_keys(batch: PackedBatch) -> list[bytes | None]:
    """What each row's disturbance table depends on (None: the row has no sinusoid)."""
    keys: list[bytes | None] = []
    for i in range(batch.floats.shape[0]):
        if not batch.ints[i, L.INTS.span(L.I_TERMS)].any():
            keys.append(None)
            continue
        keys.append(
            b"".join(
                (
                    batch.floats[i, [L.F_DT, *L.FLOATS.span(L.F_BIAS)]].tobytes(),
                    batch.ints[i, [L.I_STEPS, *L.INTS.span(L.I_TERMS)]].tobytes(),
                    batch.terms[i].tobytes(),
                )
            )
        )
    return keys


#: what a run's reference depends on: the path (its code and parameters), the time grid (dt, steps,
#: the control period m, the coupling's stages) and the heading held where the path stops (start psi)
_REFERENCE_FLOATS = [*L.FLOATS.span(L.F_PATH), L.F_DT, L.F_START + 2]
_REFERENCE_INTS = [L.I_PATH, L.I_STEPS, L.I_CTRL_STEPS, L.I_COUPLING]


def reference_groups(batch: PackedBatch) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(group of each row, -1 for none; the first row of each group) for the reference tables.

    Rows with the same trajectory, time grid and start heading read the same reference at every sample
    (and rk3 stage): the path's sin/cos, eq. (16)'s atan2, sqrt and divisions, computed once per batch
    by the same calls (``batch_loop.fill_reference``), so the values are each run's own."""
    return _reference_grouping(batch)[1:]


def _reference_grouping(batch: PackedBatch) -> tuple[list[bytes | None], NDArray[np.int64], NDArray[np.int64]]:
    """(each row's key, the group of each row, the first row of each group): reference_groups with the keys."""
    keys = _reference_keys(batch)
    row_bytes = reference_stages(batch) * L.N_REFERENCE * 8
    return (keys, *_groups(keys, batch.ints[:, L.I_STEPS] + 1, row_bytes, REFERENCE_TABLES_MAX_BYTES))


def _reference_keys(batch: PackedBatch) -> list[bytes | None]:
    """What each row's reference table depends on."""
    return [
        batch.floats[i, _REFERENCE_FLOATS].tobytes() + batch.ints[i, _REFERENCE_INTS].tobytes()
        for i in range(batch.floats.shape[0])
    ]


#: Most memory (bytes) the tables kept from one batch for the next take in one process: a campaign's
#: chunks are batches whose runs share the same disturbance and reference, so each table is computed
#: once per process instead of once per chunk (a 500 s run's: 1.2 MB of forces, 10 ms on one thread)
TABLES_KEPT_MAX_BYTES = 64 * 2**20
_TABLES_KEPT: collections.OrderedDict[bytes, NDArray[np.float64]] = collections.OrderedDict()
_TABLES_LOCK = threading.Lock()
#: tables taken from the kept ones ("kept") and computed ("computed") by this process
TABLE_COUNTS: dict[str, int] = {"kept": 0, "computed": 0}


def _take_kept(key: bytes, into: NDArray[np.float64]) -> bool:
    """Copy the table kept under ``key`` into ``into`` (its first rows); False when none is kept."""
    with _TABLES_LOCK:
        kept = _TABLES_KEPT.get(key)
        if kept is None:
            return False
        _TABLES_KEPT.move_to_end(key)
    into[: kept.shape[0]] = kept
    TABLE_COUNTS["kept"] += 1
    return True


def _keep(key: bytes, table: NDArray[np.float64]) -> None:
    """Keep a copy of a computed table, the least recently used ones given up beyond the budget."""
    TABLE_COUNTS["computed"] += 1
    if table.nbytes > TABLES_KEPT_MAX_BYTES:
        return
    copy = table.copy()
    with _TABLES_LOCK:
        _TABLES_KEPT[key] = copy
        total = sum(t.nbytes for t in _TABLES_KEPT.values())
        while total > TABLES_KEPT_MAX_BYTES:
            total -= _TABLES_KEPT.popitem(last=False)[1].nbytes


def _tables_for(
    keys: list[bytes | None],
    first: NDArray[np.int64],
    lengths: NDArray[np.int64],
    tables: NDArray[np.float64],
    kind: bytes,
) -> tuple[NDArray[np.int64], list[bytes]]:
    """Fill the groups' tables that are kept; (the first rows of the others, their keys) to compute."""
    todo: list[int] = []
    todo_keys: list[bytes] = []
    for g, row in enumerate(first):
        key = keys[int(row)]
        assert key is not None  # a group's rows have a key
        key = kind + key
        if not _take_kept(key, tables[g, : int(lengths[row])]):
            todo.append(g)
            todo_keys.append(key)
    return np.asarray(todo, dtype=np.int64), todo_keys


def reference_stages(batch: PackedBatch) -> int:
    """The rk3 stages a reference table holds per sample: 3 when a run of the batch is continuous (its
    controller is evaluated at every stage), else 1 (the sampled coupling reads the samples only). One
    stage keeps a table's rows contiguous and a third of the size: a 500 s run at dt = 0.03 s reads 1.5 MB
    instead of 4.4 MB, streamed once per run."""
    return 3 if bool(np.any(batch.ints[:, L.I_COUPLING] == L.COUPLING_CONTINUOUS)) else 1


def run_packed(batch: PackedBatch, threads: int | None = None) -> NDArray[np.float64]:
    """One row of OUTPUT_COLUMNS (layout) per run (NaN where a metric does not apply or the run diverged).

    ``threads``: numba threads over runs (None: numba's default, all cores; 1: serial)."""
    k = _compile()
    n = batch.floats.shape[0]
    out = np.full((n, len(L.OUTPUT_COLUMNS)), np.nan)
    if n == 1:  # one run, in this thread: no table (a group has two rows or more), no thread count to set
        none = np.full(1, -1, dtype=np.int64)
        k["many"](batch.floats, batch.ints, batch.terms, none, np.empty((0, 0, 3, 3)), none, _NO_REFS, out)
        return out
    steps_of = batch.ints[:, L.I_STEPS]
    fkeys, group, first = _force_grouping(batch)
    steps = int(max((steps_of[r] for r in first), default=0))
    tables = np.empty((len(first), steps, 3, 3))
    stages = reference_stages(batch)
    rkeys, rgroup, rfirst = _reference_grouping(batch)
    rsteps = int(max((steps_of[r] + 1 for r in rfirst), default=0))
    refs = np.empty((len(rfirst), rsteps, stages, L.N_REFERENCE))
    # the tables an earlier batch of this process computed are copied; the others computed, then kept
    ftodo, ftodo_keys = _tables_for(fkeys, first, steps_of, tables, b"forces")
    rtodo, rtodo_keys = _tables_for(rkeys, rfirst, steps_of + 1, refs, b"reference %d" % stages)
    new_tables = np.empty((len(ftodo), steps, 3, 3))
    new_refs = np.empty((len(rtodo), rsteps, stages, L.N_REFERENCE))
    import numba

    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    try:
        if len(ftodo) or len(rtodo):
            k["fill"](batch.floats, batch.ints, batch.terms, first[ftodo], new_tables, rfirst[rtodo], new_refs)
            for todo, keys, firsts, lengths, new, into in (
                (ftodo, ftodo_keys, first, steps_of, new_tables, tables),
                (rtodo, rtodo_keys, rfirst, steps_of + 1, new_refs, refs),
            ):
                for j, g in enumerate(todo):
                    into[g] = new[j]
                    _keep(keys[j], new[j, : int(lengths[firsts[g]])])
        k["many"](batch.floats, batch.ints, batch.terms, group, tables, rgroup, refs, out)
    finally:
        numba.set_num_threads(previous)
    return out


_NO_REFS = np.empty((0, 0, 1, L.N_REFERENCE))


def run_batch(scenarios: Sequence[Scenario], threads: int | None = None) -> list[dict[str, float | None]]:
    """The metrics, limit columns and diverged_at of each scenario, as the engine's run gives them.

    Keys absent from a dict (or None) mean what they mean for the engine: the metric does
    not apply to that controller, or the run diverged (then only ``diverged_at`` is set)."""
    out = run_packed(pack(scenarios), threads)
    rows: list[dict[str, float | None]] = []
    for values in out:
        row: dict[str, float | None] = {}
        diverged = values[-1]
        row["diverged_at"] = None if math.isnan(diverged) else float(diverged)
        if row["diverged_at"] is None:
            for name, value in zip(L.OUTPUT_COLUMNS[:-1], values[:-1], strict=True):
                if not math.isnan(value):
                    row[name] = float(value)
        rows.append(row)
    return rows
