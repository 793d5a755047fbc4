#!/usr/bin/env python3
"""Write the hostile YAML corpus: tests/data/hostile_yaml/<kind>/<case>.yaml and expected.json.

    python tools/hostile_yaml.py            # (re)write the corpus
    python tools/hostile_yaml.py --check    # exit 1 if the committed corpus differs from what this writes

Every kind of file the project reads (scenario, vessel, campaign, tuning, gains,
params) gets the same YAML-level attacks (recursive aliases and merge keys,
alias bombs, deep nesting, oversize and binary files, unsafe tags, numbers that
cost quadratic time, broken syntax), each placed in a real field of one of the
committed files of that kind, and a few refusals of its own fields. Each case
maps to a fragment that the error message must contain (expected.json); the
test (tests/unit/test_hostile_yaml.py) runs every file through the kind's loader.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "data" / "hostile_yaml"

GAINS = "".join(
    f"{k}: {v}\n"
    for k, v in (("k_x", 20.0), ("k_psi", 2.0), ("lambda_1", 0.1), ("lambda_2", 0.1), ("Gamma_1", 0.1))
    + (("Gamma_2", 0.1), ("beta_1", 0.1), ("beta_2", 0.1), ("gamma", 10.0))
)

# The base files: copies of committed configuration files (so that the corpus does not move when they
# are edited), each a valid file of its kind; the attacks replace one line's value or one field.
#: config/scenarios/sirene_linear_const.yaml, with the gains written out
SCENARIO = """\
# Paper scenario: SIRENE, linear trajectory, constant disturbances (64) (Tables 2/3).
name: sirene_linear_const
vessel:
  file: sirene.yaml
controller:
  type: iqv
  W: 0.2                # nominal model = (1 - W) x true parameters
  gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
          beta_1: 0.1, beta_2: 0.1, gamma: 10.0}   # eq. (69)
trajectory:
  type: linear          # eq. (62): p_d = [0.4 t, 0.2 t]
  start: [0.0, 0.0]     # m
  velocity: [0.4, 0.2]  # m/s
start_pose: [-5.0, 2.0, 0.0]   # x (m), y (m), psi (rad), NED
disturbance:
  type: constant        # eq. (64)
  f_u: 12.0             # N
  f_v: -1.5             # N
  f_r: 2.0              # N m
dt: 0.03                # s
duration: 200.0          # s
coupling: sampled       # or continuous (the paper's Simulink semantics)
"""

#: config/vessels/sirene.yaml
VESSEL = """\
# SIRENE underwater vehicle, 3-DOF horizontal-plane model.
# Source: Herman, "A Quasi-Velocity-Based Tracking Controller for a Class of
# Underactuated Marine Vehicles", Table 1 (from refs. [59,62]) and the extra
# parameters of Section 5.1 (m23, Y_r, N_v and the six cross-drag terms).
# Damping coefficients are non-negative and multiply absolute velocities.
name: sirene
m11: 2234.5        # kg, m - X_udot (Table 1)
m22: 2234.5        # kg, m - Y_vdot (Table 1)
m23: -700.0        # kg m, m x_g - Y_rdot (Section 5.1)
m33: 2000.0        # kg m^2, J_z - N_rdot (Table 1)
X_u: 0.0           # kg/s (Table 1)
X_abs_u_u: 35.4090 # kg/m, X_|u|u (Table 1)
Y_v: 346.0         # kg/s (Table 1)
Y_abs_v_v: 667.5552 # kg/m, Y_|v|v (Table 1)
Y_abs_r_v: 10.0    # kg, Y_|r|v (Section 5.1)
Y_r: 10.0          # kg m/s (Section 5.1)
Y_abs_v_r: 10.0    # kg, Y_|v|r (Section 5.1)
Y_abs_r_r: 10.0    # kg m, Y_|r|r (Section 5.1)
N_v: 10.0          # kg m/s (Section 5.1)
N_abs_v_v: 10.0    # kg, N_|v|v (Section 5.1)
N_abs_r_v: 10.0    # kg m, N_|r|v (Section 5.1)
N_r: 1427.2        # kg m^2/s (Table 1)
N_abs_v_r: 10.0    # kg m, N_|v|r (Section 5.1)
N_abs_r_r: 26036.0 # kg m^2, N_|r|r (Table 1)
limits:
  tau_u_max: 500.0 # N (Section 5.1.1)
  tau_r_max: 500.0 # N m (Section 5.1.1)
  u_max: 2.0       # m/s (Section 5.1.1)
  v_max: 0.8       # m/s (Section 5.1.1)
"""

#: config/campaigns/start_pose_spread.yaml
CAMPAIGN = """\
# Start pose: uniform over a 5 m disk around the paper's start pose, heading offset
# uniform in [-pi, pi] (the paper starts every run at psi = 0).
name: start_pose_spread
description: >
  IQV with the paper's gains and W = 0.2 on the cycloid with variable disturbances,
  started anywhere within 5 m of the paper's start pose with any heading.
seed: 20261218
runs: 120
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  start_pose: {disk: {radius: 5.0, psi: [-3.14159, 3.14159]}}
"""

#: config/tuning/sirene_iqv.yaml (its campaigns are looked up in config/tuning)
TUNING = """\
# Tune the IQV controller's gains for SIRENE over randomised conditions.
#   iqv-tune config/tuning/sirene_iqv.yaml --out docs/tuning/sirene_iqv
# 12 runs of 150 s per trial (about 3 s of CPU), 48 trials: a few minutes on 2 cores.
name: sirene_iqv
description: IQV gains for SIRENE, W = 0.2, robust to plant error, disturbances, currents and start poses.
controller: {type: iqv, W: 0.2}
gains:                              # searched: ranges around the paper's (69), log scale across decades
  k_x: {low: 2.0, high: 100.0, log: true}
  k_psi: {low: 0.1, high: 10.0, log: true}
  lambda_1: {low: 0.01, high: 2.0, log: true}
  lambda_2: {low: 0.01, high: 2.0, log: true}
  Gamma_1: {low: 0.01, high: 10.0, log: true}
  Gamma_2: {low: 0.01, high: 10.0, log: true}
  beta_1: {low: 0.01, high: 10.0, log: true}
  beta_2: {low: 0.01, high: 10.0, log: true}
fixed: {gamma: 10.0}                # tanh slope, kept at the paper's value
baseline: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
           beta_1: 0.1, beta_2: 0.1, gamma: 10.0}   # eq. (69)
train: sirene_conditions.yaml
heldout: {campaign: sirene_conditions.yaml, seed: 777002, runs: 10}   # 20 runs never seen by the search
objective:
  statistic: mean
  rms_weight: 1.0                   # per m of RMS ||e||
  miac_weight: 0.1                  # per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max
  above_limit_weight: 0.01          # per s with |tau_u| > 500 N or |tau_r| > 500 N m
  diverged_penalty: 10.0
search: {sampler: tpe, seed: 1, trials: 48, batch: 4}
"""

#: config/nodes/sirene_controller.yaml, with the gains written out
PARAMS = """\
# controller_node parameters: the IQV controller with the SIRENE gains (69).
iqv_controller:
  ros__parameters:
    use_sim_time: true
    vessel_file: sirene.yaml
    W: 0.2
    sample_period: 0.03
    gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
            beta_1: 0.1, beta_2: 0.1, gamma: 10.0}
"""

#: kind -> (base file text, the line prefix whose value the YAML-level attacks replace)
KINDS: dict[str, tuple[str, str]] = {
    "scenario": (SCENARIO, "  start: "),
    "vessel": (VESSEL, "m23: "),
    "campaign": (CAMPAIGN, "runs: "),
    "tuning": (TUNING, "fixed: "),
    "gains": ("# IQV gains, eq. (69)\n" + GAINS, "k_psi: "),
    "params": (PARAMS, "    W: "),
}

Case = tuple[bytes, str]  # (file contents, fragment the message must contain)


def _slot(base: str, prefix: str, value: str) -> str:
    """``base`` with the value of the line starting with ``prefix`` replaced by ``value`` (comment dropped)."""
    lines = base.splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.startswith(prefix)]
    assert len(hits) == 1, (prefix, hits)
    lines[hits[0]] = prefix + value + "\n"
    return "".join(lines)


def _flow(items: list[str]) -> str:
    return "[" + ", ".join(items) + "]"


def _laughs(levels: int, width: int, mapping: bool) -> str:
    """A "billion laughs": level i holds ``width`` aliases of level i - 1."""
    out = []
    for i in range(levels):
        if mapping:
            body = ", ".join(f"k{j}: {'*m' + str(i - 1) if i else j}" for j in range(width))
            out.append(f"&m{i} {{{body}}}")
        else:
            body = ", ".join([f"*l{i - 1}" if i else "1"] * width)
            out.append(f"&l{i} [{body}]")
    return _flow(out)


def _merge_bomb(levels: int, width: int) -> str:
    """Each level merges the previous one ``width`` times (merge keys repeat the pairs)."""
    out = ["&g0 {" + ", ".join(f"k{j}: {j}" for j in range(width)) + "}"]
    for i in range(1, levels):
        out.append(f"&g{i} {{<<: [{', '.join([f'*g{i - 1}'] * width)}], level{i}: {i}}}")
    return _flow(out)


def _nested(depth: int, mapping: bool) -> str:
    return ("{a: " * depth + "1" + "}" * depth) if mapping else ("[" * depth + "1" + "]" * depth)


def yaml_attacks(base: str, prefix: str) -> dict[str, Case]:
    """The attacks on the YAML layer, the same for every kind."""

    def at(value: str, fragment: str) -> Case:
        return _slot(base, prefix, value).encode("utf-8"), fragment

    def whole(text: str | bytes, fragment: str) -> Case:
        return (text.encode("utf-8") if isinstance(text, str) else text), fragment

    recursive = "(a recursive alias)"
    expanded = "values once aliases are expanded"
    constructor = "could not determine a constructor"
    pad = "#" * 99 + "\n"
    return {
        # aliases that name a list or mapping from inside it (PyYAML builds a cyclic graph)
        "recursive_alias_list": at("&n [*n]", recursive),
        "recursive_alias_map": at("&n {a: *n}", recursive),
        "recursive_alias_deep": at("&a [1, [2, {b: [3, *a]}]]", recursive),
        "recursive_alias_inner_anchor": at("&a [&b [*a]]", recursive),
        "recursive_alias_as_key": at("&a {? *a : 1}", recursive),
        "recursive_alias_twice": at("&a [&b {x: *b}, *a]", recursive),
        "self_merge": at("&a {<<: *a}", recursive),
        "self_merge_list": at("&a {x: 1, <<: [*a]}", recursive),
        "self_merge_nested": at("&a {<<: {<<: *a}}", recursive),
        "self_merge_sibling": at("&a {b: &b {<<: *a}}", recursive),
        # aliases and merge keys that expand past the limits
        "billion_laughs_lists": at(_laughs(9, 10, mapping=False), expanded),
        "billion_laughs_maps": at(_laughs(9, 10, mapping=True), expanded),
        "merge_key_bomb": at(_merge_bomb(8, 10), expanded),
        "merge_wide": at(
            _flow(
                ["&w {" + ", ".join(f"k{j}: {j}" for j in range(100)) + "}", "{<<: [" + ", ".join(["*w"] * 60) + "]}"]
            ),
            expanded,
        ),
        "alias_wide": at(_flow(["&w " + _flow(["1"] * 500)] + ["*w"] * 30), expanded),
        "alias_every_value": at(_flow([f"&a{i} {i}, *a{i}" for i in range(5100)]), expanded),
        "alias_long_string": at(_flow(["&s " + "x" * 100_000] + ["*s"] * 12), "characters of values once aliases"),
        "values_over_limit": at(_flow(["1"] * 10_001), expanded),
        "keys_over_limit": at("{" + ", ".join(f"k{i}: {i}" for i in range(5_001)) + "}", expanded),
        # nesting
        "nested_lists_5000": at(_nested(5000, mapping=False), "nested deeper than 32 levels"),
        "nested_maps_5000": at(_nested(5000, mapping=True), "nested deeper than 32 levels"),
        "nested_lists_40": at(_nested(40, mapping=False), "nested deeper than 32 levels"),
        "nested_by_alias": at(
            _flow(["&d " + _nested(20, mapping=False), "[" * 20 + "*d" + "]" * 20]), "once alias *d is expanded"
        ),
        # anchors and aliases that do not resolve
        "undefined_alias": at("*nowhere", "found undefined alias 'nowhere'"),
        "duplicate_anchor": at("[&a 1, &a 2]", "found duplicate anchor 'a'"),
        # tags
        "python_object_tag": at('!!python/object/apply:os.system ["true"]', constructor),
        "python_name_tag": at("!!python/name:os.system", constructor),
        "python_module_tag": at("!!python/module:os", constructor),
        "local_tag": at("!hostile 1", constructor),
        # numbers that cost time or cannot be a float
        "number_5000_digits": at("9" * 5000, "a number of 5000 characters"),
        "base60_int_long": at("1" + ":1" * 5000, "a number of 10001 characters"),
        "base60_float_overflow": at("1" + ":59" * 290 + ".5", "not a usable YAML value"),
        "hex_2000_digits": at("0x" + "f" * 2000, "a number of 2002 characters"),
        # structure
        "unhashable_key": at("{[a, b]: 1}", "found unhashable key"),
        "merge_scalar": at("{<<: 5}", "expected a mapping or list of mappings for merging"),
        "merge_list_of_scalars": at("{<<: [1, 2]}", "expected a mapping for merging"),
        "duplicate_key": at("{a: 1, a: 2}", "duplicate key 'a'"),
        # syntax and encoding
        "unclosed_flow": at("[1, 2", "not valid YAML"),
        "unterminated_quote": at('"abc', "not valid YAML"),
        "control_character": at("a\x07b", "unacceptable character"),
        "tab_indentation": whole(base + "extra:\n\t- 1\n", "not valid YAML"),
        "yaml_2_directive": whole("%YAML 2.0\n---\n" + base, "incompatible YAML document"),
        "multi_document": whole(base + "---\n" + base, "expected a single document"),
        "binary_nul": whole(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)), "a binary file (NUL byte"),
        "utf16": whole(base.encode("utf-16"), "a binary file (NUL byte"),
        "latin1": whole(("# Schiff f\u00fcr Versuche\n" + base).encode("latin-1"), "not UTF-8 text"),
        "oversize_comments": whole(base + pad * 2700, "byte limit"),
        "oversize_value": at('"' + "x" * 270_000 + '"', "byte limit"),
        # not a mapping at the top level
        "top_level_list": whole(
            "- " + base.replace("\n", "\n  ").rstrip() + "\n", "expected a mapping at the top level"
        ),
        "top_level_scalar": whole("just some text\n", "expected a mapping at the top level"),
        "empty": whole("", "expected a mapping at the top level"),
        "comments_only": whole("# nothing here\n", "expected a mapping at the top level"),
    }


def _replace(base: str, old: str, new: str) -> str:
    assert base.count(old) == 1, old
    return base.replace(old, new)


def field_cases(kind: str, base: str) -> dict[str, Case]:
    """Refusals of the kind's own fields (the message names the field)."""

    def r(old: str, new: str, text: str = base) -> str:
        return _replace(text, old, new)

    cases: dict[str, tuple[str, str]] = {}
    if kind == "scenario":
        cases = {
            "dt_nan": (r("dt: 0.03", "dt: .nan"), ".dt:"),
            "dt_negative": (r("dt: 0.03", "dt: -0.03"), ".dt:"),
            "steps_over_limit": (r("duration: 200.0", "duration: 1.0e12"), ".dt:"),
            "W_over_one": (r("W: 0.2", "W: 2.0"), ".controller.W"),
            "unknown_key": (base + "colour: red\n", "colour: unknown key"),
            "vessel_file_alias_list": (r("file: sirene.yaml", "file: &v [*v]"), "recursive alias"),
        }
    elif kind == "vessel":
        cases = {
            "m11_nan": (r("m11: 2234.5", "m11: .nan"), ".m11"),
            "m11_text": (r("m11: 2234.5", "m11: heavy"), ".m11"),
            "m11_infinite": (r("m11: 2234.5", "m11: 1e99999"), ".m11"),
            "unknown_key": (base + "colour: red\n", "colour: unknown key"),
        }
    elif kind == "campaign":
        cases = {
            "runs_one_billion": (r("runs: 120", "runs: 1000000000"), ".runs: expected an integer <= 1000000"),
            "runs_zero": (r("runs: 120", "runs: 0"), ".runs: expected an integer >= 1"),
            "runs_times_cells": (
                r(
                    "grid:\n",
                    "grid:\n  controller.W: " + _flow([f"0.{i:03d}" for i in range(1, 1000)]) + "\n",
                    r("runs: 120", "runs: 1000"),
                ),
                "1998 cells x 1000 runs = 1998000 runs, more than 1000000",
            ),
            "cells_over_limit": (
                r(
                    "grid:\n",
                    "grid:\n  controller.gains.k_x: "
                    + _flow([str(i) for i in range(1, 101)])
                    + "\n  controller.gains.k_psi: "
                    + _flow([str(i) for i in range(1, 101)])
                    + "\n",
                ),
                ".grid: 20000 cells",
            ),
            "truncnormal_no_mass": (
                r(
                    "  start_pose:",
                    "  controller.gains.k_x: {dist: truncnormal, mean: 0, std: 1, low: 50, high: 60}\n  start_pose:",
                ),
                "puts probability 0 on [50, 60]",
            ),
            "uniform_span_overflow": (
                r(
                    "  start_pose:",
                    "  controller.gains.k_x: {dist: uniform, low: -1.0e308, high: 1.0e308}\n  start_pose:",
                ),
                "beyond float range",
            ),
            "normal_std_overflow": (
                r("  start_pose:", "  controller.gains.k_x: {dist: normal, mean: 1, std: 1.0e307}\n  start_pose:"),
                "beyond float range",
            ),
        }
    elif kind == "tuning":
        cases = {
            "trials_one_billion": (
                r("trials: 48", "trials: 1000000000"),
                ".search.trials: expected an integer <= 10000",
            ),
            "batch_one_billion": (
                r("batch: 4", "batch: 1000000000"),
                ".search.batch: expected an integer <= 1000",
            ),
            "heldout_runs_one_billion": (
                r("runs: 10}", "runs: 1000000000}"),
                ".heldout.runs: expected an integer <= 10000",
            ),
            "train_runs_times_cells": (
                r("train: sirene_conditions.yaml", "train: {campaign: sirene_conditions.yaml, runs: 9000}"),
                ".train: campaign sirene_conditions has 18000 runs, more than the 10000 of a tuning",
            ),
            "sampler_unknown": (r("sampler: tpe", "sampler: magic"), ".search.sampler"),
            "gain_range_nan": (
                r("k_x: {low: 2.0, high: 100.0, log: true}", "k_x: {low: .nan, high: 100.0, log: true}"),
                ".gains.k_x.low",
            ),
        }
    elif kind == "gains":
        cases = {
            "k_x_nan": (r("k_x: 20.0", "k_x: .nan"), "k_x"),
            "k_x_text": (r("k_x: 20.0", "k_x: fast"), "k_x"),
            "unknown_gain": (base + "k_z: 1.0\n", "k_z"),
            "params_layout_wrong_controller": (
                "iqv_controller:\n  ros__parameters:\n    controller_type: cl\n    gains: {"
                + GAINS.strip().replace("\n", ", ")
                + "}\n",
                "controller_type 'cl'",
            ),
        }
    elif kind == "params":
        cases = {
            "node_entry_scalar": ("iqv_controller: 5\n", "iqv_controller: expected a mapping"),
            "parameters_list": ("iqv_controller:\n  ros__parameters: [1, 2]\n", "ros__parameters: expected a mapping"),
            "no_parameters": ("iqv_controller:\n  parameters: {}\n", "no ros__parameters"),
            "parameter_at_node_level": ("iqv_controller:\n  W: 0.2\n", "W: expected a mapping of a node's"),
            "integer_node_name": ("7:\n  ros__parameters: {W: 0.2}\n", "expected a node name"),
        }
    return {k: (v.encode("utf-8"), frag) for k, (v, frag) in cases.items()}


def corpus() -> dict[str, dict[str, Case]]:
    return {kind: {**yaml_attacks(base, slot), **field_cases(kind, base)} for kind, (base, slot) in KINDS.items()}


def write(out: Path) -> None:
    expected: dict[str, dict[str, str]] = {}
    for kind, cases in corpus().items():
        (out / kind).mkdir(parents=True, exist_ok=True)
        for old in (out / kind).glob("*.yaml"):
            old.unlink()
        for name, (data, _) in cases.items():
            (out / kind / f"{name}.yaml").write_bytes(data)
        expected[kind] = {name: fragment for name, (_, fragment) in cases.items()}
    (out / "expected.json").write_text(json.dumps(expected, indent=1, sort_keys=True) + "\n")


def differences(out: Path) -> list[str]:
    """What the committed corpus lacks or holds differently from what write() produces."""
    diffs = []
    for kind, cases in corpus().items():
        on_disk = {p.stem for p in (out / kind).glob("*.yaml")}
        diffs += [f"{kind}/{n}.yaml: not generated" for n in sorted(on_disk - set(cases))]
        for name, (data, _) in cases.items():
            p = out / kind / f"{name}.yaml"
            if not p.is_file() or p.read_bytes() != data:
                diffs.append(f"{kind}/{name}.yaml: differs")
    expected = {k: {n: f for n, (_, f) in c.items()} for k, c in corpus().items()}
    exp_path = out / "expected.json"
    if not exp_path.is_file() or json.loads(exp_path.read_text()) != expected:
        diffs.append("expected.json: differs")
    return diffs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed corpus instead of writing it")
    args = ap.parse_args(argv)
    if args.check:
        diffs = differences(OUT)
        print("\n".join(diffs) or "hostile YAML corpus up to date")
        return 1 if diffs else 0
    write(OUT)
    print(f"wrote {sum(len(c) for c in corpus().values())} files under {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
