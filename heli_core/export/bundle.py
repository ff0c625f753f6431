"""A tuned controller as a folder of files to fly: the C controller, its constants (params.h and
params.json), a Makefile, a recorded run that `make check` replays against the kernel's outputs,
a Simulink S-function template and a README (docs/EXPORT.md)."""

from __future__ import annotations

import io
import json
import math
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from .. import kernel as K
from ..decision import PRESETS, ParameterError, dict_from_vector
from ..options import RIG_ROTOR_THRUST_MAX, ModelOptions, options_for_profile, profile_of, profile_scenarios
from ..pid import PID_PARAM_NAMES, PID_PRESETS
from ..simulate import pack, resolve_params, simulate
from .config import ControllerConfig, ExportError, controller_config, sampled_options
from .native import C_DIR

REPLAY_SECONDS = 2.0  # [s] of the nominal run recorded into replay.csv (2001 samples at 1 kHz)
COPIED = ("helitune_controller.h", "helitune_controller.c", "replay.c", "sfun_helitune.c")
MAKEFILE = """\
# HeliTune's exported controller. `make` builds the controller's object and static library and
# the replay program; `make check` replays replay.csv (the kernel's own run) and compares.
# -ffp-contract=off: no fused multiply-add (it would round once where the kernel rounds twice);
# never -ffast-math. sqrt is the only <math.h> function used (-lm where it is not inlined).
CC ?= cc
CFLAGS ?= -std=c99 -O2 -ffp-contract=off -fno-math-errno -Wall -Wextra -pedantic
LDLIBS ?= -lm

all: libhelitune_controller.a replay

helitune_controller.o: helitune_controller.c helitune_controller.h
\t$(CC) $(CFLAGS) -c -o $@ helitune_controller.c

libhelitune_controller.a: helitune_controller.o
\t$(AR) rcs $@ helitune_controller.o

replay: replay.c helitune_controller.o helitune_controller.h params.h
\t$(CC) $(CFLAGS) -o $@ replay.c helitune_controller.o $(LDLIBS)

check: replay
\t./replay replay.csv

clean:
\trm -f helitune_controller.o libhelitune_controller.a replay

.PHONY: all check clean
"""


@dataclass
class ControllerExport:
    """The files of one export (relative path -> text), to write or to zip under ``folder``."""

    folder: str
    files: dict[str, str]
    config: ControllerConfig
    figures: dict[str, Any] = field(default_factory=dict)

    def write(self, out_dir: str | Path) -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for name, text in self.files.items():
            path = out / name
            path.write_text(text)
            written.append(path)
        return written

    def zip_bytes(self) -> bytes:
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, text in self.files.items():
                archive.writestr(f"{self.folder}/{name}", text)
        return buffer.getvalue()


def _c_comment(text: str) -> str:
    """Text safe inside a C block comment."""
    return text.replace("*/", "* /")


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def _hex(value: float) -> str:
    """A C99 hexadecimal float literal: exact, no decimal rounding on the way."""
    return float(value).hex()


def _figures(x: Any, kind: str, options: ModelOptions, scenarios: Sequence[str]) -> dict[str, Any]:
    """RMSE, IACS, divergence and the rotors' peak demand in each scenario (the kernel's figures)."""
    rows = {}
    for scenario in scenarios:
        r = simulate(x, scenario, options, kind, max_points=2)
        peak = r.actuators.peak_demand if r.actuators else math.nan
        saturated = max(r.actuators.saturated_front, r.actuators.saturated_back) if r.actuators else 0.0
        rows[scenario] = {"rmse": r.rmse, "iacs": r.iacs if math.isfinite(r.iacs) else None, "diverged": r.diverged,
                          "t_end": r.t_end, "peak_demand": peak if math.isfinite(peak) else None,
                          "saturated": saturated}
    return rows


def _figure_lines(title: str, rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [title]
    for scenario, row in rows.items():
        state = f"diverged at t = {row['t_end']:.3f} s" if row["diverged"] else "bounded"
        iacs = "n/a" if row["iacs"] is None else f"{row['iacs']:.6g}"
        peak = "n/a" if row["peak_demand"] is None else f"{row['peak_demand']:.4g} N"
        lines.append(f"  {scenario:<16} RMSE {row['rmse']:.6g}  IACS {iacs}  peak rotor demand {peak}  {state}")
    return lines


def params_header(config: ControllerConfig, source: Mapping[str, Any], figures: Mapping[str, Any]) -> str:
    """params.h: HELITUNE_PARAMS_INIT, every constant as an exact hex float, and where they came from."""
    src = json.dumps(dict(source), sort_keys=True, default=str)
    comment = [f"HeliTune export: {src}", ""]
    comment += _figure_lines(f"Figures of this controller as exported ({config.sample_time * 1000:g} ms samples), "
                             "the kernel's:", figures["exported"])
    if figures.get("tuned"):
        comment += [""] + _figure_lines("As tuned (a continuous-time controller):", figures["tuned"])
    comment += ["", "Every value is a C99 hexadecimal float: exactly the double the kernel used",
                "(params.json has the same values in decimal, at full precision)."]
    body = "\n".join(f" * {_c_comment(line)}".rstrip() for line in comment)

    def field_line(name: str, value: str) -> str:
        return f"    .{name} = {value}, \\"

    coef = list(config.coef) + [0.0] * (40 - len(config.coef))
    lines = [
        field_line("controller", "HELITUNE_FUZZY" if config.controller == "fuzzy" else "HELITUNE_PID"),
        "    .coef = { \\",
        *[f"        {', '.join(_hex(c) for c in coef[i:i + 4])}, \\" for i in range(0, 40, 4)],
        "    }, \\",
        field_line("eta", "{" + ", ".join(_hex(e) for e in config.eta) + "}"),
    ]
    for name, value in config.to_dict().items():
        if name in ("controller", "coef", "eta"):
            continue
        if name == "count_angle":
            lines.append(field_line(name, "{" + ", ".join(_hex(v) for v in value) + "}"))
        elif isinstance(value, int):
            lines.append(field_line(name, str(value)))
        else:
            lines.append(field_line(name, _hex(value)))
    lines[-1] = lines[-1].rstrip(" \\").rstrip(",") + " \\"
    return "\n".join([
        "/*", body, " */", "#ifndef HELITUNE_PARAMS_H", "#define HELITUNE_PARAMS_H", "",
        '#include "helitune_controller.h"', "",
        f"#define HELITUNE_SOURCE {_c_string(str(source.get('name') or src))}", "",
        "/* helitune_params params = HELITUNE_PARAMS_INIT; */",
        "#define HELITUNE_PARAMS_INIT { \\", *lines, "}", "", "#endif", "",
    ])


def references(t: float, opt: Any) -> tuple[float, float, float, float]:
    """kernel.scenario.reference in plain Python (the same libm exp, the same operations), so that
    an export compiles no kernel entry point of its own."""
    rate = opt[K.OPT_REF_RATE]
    s_ref = 1.0 / (1.0 + math.exp(-rate * (t + opt[K.OPT_REF_SHIFT])))
    ds_ref = rate * s_ref * (1.0 - s_ref)
    return (opt[K.OPT_REF_AMP_ROLL] * s_ref, opt[K.OPT_REF_AMP_ROLL] * ds_ref,
            opt[K.OPT_REF_AMP_YAW] * s_ref, opt[K.OPT_REF_AMP_YAW] * ds_ref)


def replay_csv(x: Any, kind: str, options: ModelOptions, seconds: float = REPLAY_SECONDS) -> str:
    """The kernel's nominal run, sample by sample for ``seconds``: what the controller read (counts,
    angles, rates), the references, and the kernel's outputs (replay.c's format)."""
    run = simulate(x, "nominal", options, kind)
    opt = pack("nominal", options, kind).opt
    quanta = (opt[K.OPT_Q_EPS], opt[K.OPT_Q_THETA], opt[K.OPT_Q_PSI])
    dt = opt[K.OPT_DT]
    rows = min(run.time.shape[0], int(round(seconds / dt)) + 1)
    s = run.series
    lines = ["k,count_eps,count_theta,count_psi,eps,theta,psi,deps,dtheta,dpsi,ref_eps,ref_deps,ref_psi,ref_dpsi,"
             "v1,v2,u1,u2,theta_d,f_front,f_back"]
    for k in range(rows):
        angles = (s["eps_measured"][k], s["theta_measured"][k], s["psi_measured"][k])
        counts = [int(round(a / q)) for a, q in zip(angles, quanta)]
        rates = (s["deps_measured"][k], s["dtheta_measured"][k], s["dpsi_measured"][k])
        refs = references(k * dt, opt)
        outs = (s["v1"][k], s["v2"][k], s["u1"][k], s["u2"][k], s["theta_d"][k], s["F_f"][k], s["F_b"][k])
        lines.append(",".join([str(k), *map(str, counts), *map(_hex, (*angles, *rates, *refs, *outs))]))
    return "\n".join(lines) + "\n"


def _readme(config: ControllerConfig, source: Mapping[str, Any], folder: str, figures: Mapping[str, Any],
            replay_rows: int) -> str:
    rate = 1.0 / config.sample_time
    fuzzy = config.controller == "fuzzy"
    readings = ("encoder counts (`m.counts[]`: elevation, pitch, travel, zeroed at rest; one count is "
                f"{', '.join(f'{q:.6g}' for q in config.count_angle)} rad)" if config.encoders
                else "angles in rad (`m.angles[]`: eps, theta, psi)")
    rates = ("computed inside the controller (a filtered derivative of the readings, "
             f"{config.rate_filter_bandwidth:g} rad/s): `m.rates[]` is not read" if config.rate_filtered
             else "read from `m.rates[]` (deps, dtheta, dpsi in rad/s)")
    figure_text = "\n".join(_figure_lines("Its figures, as the kernel computes them (exported sampling):",
                                          figures["exported"]))
    if figures.get("tuned"):
        figure_text += "\n\n" + "\n".join(_figure_lines(
            "As tuned, with the continuous-time controller it was tuned as:", figures["tuned"]))
    what = ("adaptive fuzzy controller (eqs. 11-18 of the paper, with HeliTune's documented options)" if fuzzy
            else "PID baseline")
    limits = f" and the limits [{config.thrust_min:g}, {config.thrust_max:g}] N" if config.rotor_limits_on else ""
    return f"""# {folder}: a HeliTune controller to fly

The {what}
that HeliTune tuned, as C99: no allocation, no globals, no libm function but `sqrt` (the kernel's own
exp, cos and atan2 are in the C file), so that its outputs are the simulation kernel's bit for bit.
Source: `{json.dumps(dict(source), sort_keys=True, default=str)}`.

```
{figure_text}
```

{_warnings(config, figures)}## Build

    make          # helitune_controller.o, libhelitune_controller.a and ./replay
    make check    # replays replay.csv ({replay_rows} samples of the kernel's nominal run): "SAME as the kernel"

Keep `-ffp-contract=off` and never use `-ffast-math`: a fused multiply-add or a reordered sum
rounds differently, and the outputs would drift from the controller that was tuned.

## Call it at {rate:g} Hz

```c
#include "helitune_controller.h"
#include "params.h"

helitune_params params = HELITUNE_PARAMS_INIT;
helitune_state state;              /* yours: no globals inside */
helitune_init(&state, &params);    /* at rest, the encoders zeroed */
every {config.sample_time * 1000:g} ms:
    helitune_measurements m;       /* this sample's readings */
    helitune_references r = {{eps_ref, deps_ref, psi_ref, dpsi_ref}};
    helitune_outputs out;
    helitune_step(&state, &m, &r, &out);
    apply out.volts_front, out.volts_back (or out.f_front, out.f_back) until the next sample
```

- The controller reads {readings}.
- The rates are {rates}.
- The references are the elevation (eps) and travel (psi) set points and their rates, in rad and
  rad/s; HeliTune's scenarios use eq. 20, `A / (1 + exp(-rate (t + shift)))`.
- It returns the commanded rotor forces `f_front`, `f_back` [N] (after the allocation{limits}),
  the same as motor voltages `volts_front`, `volts_back` = F / K_f with K_f = {config.force_per_volt:g} N/V, and
  what they were made of (v1, v2, u1 = F_f + F_b, u2 = F_f - F_b, the pitch reference theta_d, the errors).
- Its state holds the adaptive weights `state.weights[21]` (W_eps, W_psi, W_theta: 7 rules each)
  or the PID's integrals `state.integrals[3]`, the pitch-reference filter and the rate filters.
- Signs: eps, theta, psi as in eq. 1 of the paper, 0 at the start pose; a positive u1 lifts, a
  positive u2 pitches up the front.

## Simulink / QUARC

`sfun_helitune.c` is a level-2 C MEX S-function template around the controller: build it with
`mex sfun_helitune.c helitune_controller.c` beside these files. Inputs: the readings (3), the rates
(3), the references (4); outputs: the voltages (2), the forces (2), the weights (21). Its outputs
come from a copy of the state and `mdlUpdate` steps the state once per sample. HeliTune cannot
compile it without MATLAB's headers: check it in your model before flying.

## Files

- `helitune_controller.h`, `helitune_controller.c`: the controller.
- `params.h`: `HELITUNE_PARAMS_INIT`, every constant as an exact hex float; `params.json`: the same,
  with the tuned parameters by name and the figures.
- `replay.c`, `replay.csv`: the recorded run and the program that replays it.
- `sfun_helitune.c`: the Simulink template.
"""


def flight_warnings(config: ControllerConfig, figures: Mapping[str, Any]) -> list[str]:
    """What a controls engineer must know before flying it: the scenarios where the kernel's run of
    it diverged, and a peak demand beyond what the rig's rotors give (its commands then saturate)."""
    rows = figures["exported"]
    notes = []
    diverged = [name for name, row in rows.items() if row["diverged"]]
    if diverged:
        notes.append(f"It diverged in {len(diverged)} of {len(rows)} scenarios as exported ({', '.join(diverged)}): "
                     "do not fly it.")
    peaks = [row["peak_demand"] for row in rows.values() if row["peak_demand"] is not None]
    if peaks and max(peaks) > RIG_ROTOR_THRUST_MAX:
        saturated = max(row["saturated"] for row in rows.values())
        limited = (f"the limits clip its commands, in up to {100 * saturated:.1f} % of the samples"
                   if config.rotor_limits_on else "it was tuned without rotor limits")
        notes.append(f"It demands up to {max(peaks):.3g} N of a rotor; the rig's rotors give about "
                     f"{RIG_ROTOR_THRUST_MAX:g} N ({limited}).")
    return notes


def _warnings(config: ControllerConfig, figures: Mapping[str, Any]) -> str:
    notes = flight_warnings(config, figures)
    if not notes:
        return ""
    return "## Before you fly\n\n" + "\n".join(f"- {note}" for note in notes) + "\n\n"


def export_for_params(params: Any, controller: str, options: ModelOptions, source: Mapping[str, Any],
                      scenarios: Sequence[str] | None = None, replay_seconds: float = REPLAY_SECONDS
                      ) -> ControllerExport:
    """The export of these parameters under ``options`` (a continuous-time controller is exported
    sampled at 1 / dt: config.sampled_options). ``scenarios``: the figures recorded (default: the
    profile's when the options are exactly a profile's, else nominal)."""
    config = controller_config(params, controller, options)
    x = resolve_params(params, controller)
    exported = sampled_options(options)
    if scenarios is None:
        profile = profile_of(options)
        scenarios = profile_scenarios(profile) if profile else ("nominal",)
    if not (0.0 < replay_seconds <= options.t_final):
        raise ExportError("replay_seconds", f"must be in (0, t_final = {options.t_final:g}] s, got {replay_seconds}")
    figures: dict[str, Any] = {"exported": _figures(x, controller, exported, scenarios)}
    if not options.sampled:
        figures["tuned"] = _figures(x, controller, options, scenarios)
    name = str(source.get("name") or (f"job_{source['job']}" if "job" in source else "controller"))
    folder = "helitune_" + re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
    named = (dict_from_vector(x) if controller == "fuzzy" else dict(zip(PID_PARAM_NAMES, map(float, x))))
    replay = replay_csv(x, controller, exported, replay_seconds)
    files = {name_: (C_DIR / name_).read_text() for name_ in COPIED}
    files["params.h"] = params_header(config, source, figures)
    files["params.json"] = json.dumps({
        "source": dict(source), "controller": controller, "parameters": named,
        "options_tuned": options.to_dict(), "options_exported": exported.to_dict(),
        "constants": config.to_dict(), "figures": figures,
    }, indent=1, default=str, allow_nan=False) + "\n"
    files["Makefile"] = MAKEFILE
    files["replay.csv"] = replay
    files["README.md"] = _readme(config, source, folder, figures, replay.count("\n") - 1)
    return ControllerExport(folder, files, config, figures)


def export_for_preset(name: str, profile: str | None = None, replay_seconds: float = REPLAY_SECONDS
                      ) -> ControllerExport:
    """The export of a published preset (fuzzy or PID) under its own profile; asking for another
    profile is refused (the preset was not tuned on it)."""
    if name in PRESETS:
        record, controller = PRESETS[name], "fuzzy"
    elif name in PID_PRESETS:
        record, controller = PID_PRESETS[name], "pid"
    else:
        raise ParameterError("preset", f"unknown preset {name!r}; valid: {', '.join([*PRESETS, *PID_PRESETS])}")
    own = record["profile"]
    if profile is not None and profile != own:
        raise ExportError("profile", f"preset {name!r} was tuned on the {own!r} profile, not {profile!r}: "
                                     f"export it with profile {own!r}")
    options = options_for_profile(own)
    source = {"name": name, "preset": name, "profile": own, "label": record.get("label", name),
              "found_by": record.get("source", "")}
    return export_for_params(record["vector"], controller, options, source, replay_seconds=replay_seconds)
