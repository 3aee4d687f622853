"""After setup (scripts/setup.sh compiles the kernels into numba's disk cache), no planning call
compiles a kernel inside its time limit: a kernel compiled there cost 12.7 s of a 60 s answer
(scripts/setup.sh) and put two 60 s CLI calls past 150 s (issue 42).

One process plans, through the CLI as a user would, with each optimiser, both methods, the
element targets of the paper's examples, two-body and J2, and a campaign of two servicers; after
each call it counts the compilations of every msfi_core kernel (numba's cache misses)."""
import json
import os
import subprocess
import sys

from msfi_core.model.scenario import DATA

PROBE = r"""
import json, sys
from numba.core.dispatcher import Dispatcher
from msfi_core import cli


def compiled():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("msfi_core"):
            for attr, obj in list(vars(mod).items()):
                if isinstance(obj, Dispatcher) and sum(obj.stats.cache_misses.values()):
                    out[f"{name}.{attr}"] = sum(obj.stats.cache_misses.values())
    return out


for argv in json.loads(sys.argv[1]):
    before = compiled()
    rc = cli.main(argv)
    after = compiled()
    print(json.dumps({"argv": argv, "rc": rc,
                      "compiled": {k: v - before.get(k, 0) for k, v in after.items() if v != before.get(k, 0)}}))
"""


def _campaign(tmp_path) -> str:
    ex2 = json.loads((DATA / "paper_example2.json").read_text())
    raw = dict(ex2, targets=ex2["targets"][:3], optimizer={"algorithm": "beam", "beam_width": 10, "seed": 1})
    second = {"id": "east", "elements": {"a_km": 6990.0, "e": 0.0, "i_deg": 97.0, "raan_deg": 139.0, "argp_deg": 0.0,
                                         "nu_deg": 40.0}, "mass_kg": 1500.0, "isp_s": 300.0}
    raw["servicers"] = [dict(raw.pop("servicer"), id="west"), second]
    path = tmp_path / "campaign.json"
    path.write_text(json.dumps(raw))
    return str(path)


def test_no_kernel_compiles_inside_a_planning_call_after_setup(tmp_path):
    small = ["--population", "20", "--generations", "2"]
    calls = [
        ["plan", "tle_demo", "--targets", "1,2,3", "--algorithm", "beam", *small],
        ["plan", "paper_example2", *small],
        ["plan", "tle_demo", "--targets", "1,2", "--dynamics", "two_body", "--algorithm", "hega",
         "--method", "nonrepair", *small],
        ["plan", _campaign(tmp_path)],
    ]
    calls = [[*c, "-o", str(tmp_path / f"plan{k}.json")] for k, c in enumerate(calls)]
    # the CLI's default kernels (portable: NUMBA_CPU_NAME=generic), which setup compiled
    env = dict(os.environ, NUMBA_CPU_NAME="generic")
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(calls)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == len(calls), proc.stdout[-2000:]
    for row in rows:
        assert row["rc"] == 0, row
        assert row["compiled"] == {}, f"{' '.join(row['argv'][:3])}: compiled inside the call: {row['compiled']}"
