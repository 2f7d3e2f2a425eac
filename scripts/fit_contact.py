#!/usr/bin/env python3
"""Coordinate search of one material's contact law against real cuts (session 25).

How `specimens/torque_level/*.toml` and the `load_hold_share` of
`scenarios/paper_twin_passes.toml` were fitted (docs/results.md, "The force reference, and a
thick-stock regime"). It drives the cutbench binary: for each trial it writes the material file
into a scratch copy of the scenario, generates the scenario's episodes of that material's
specimens and scores `cutbench compare` against a real root. Fit against one half of the real
cuts and score on the other: `--make-halves` writes two roots of symlinks (odd and even
repetitions) beside each other.

    python3 scripts/fit_contact.py --make-halves "$CUTBENCH_REAL_DATA" /tmp/halves
    python3 scripts/fit_contact.py --material lvl --specimens 1,2,3,4,5 \\
        --real /tmp/halves/real_odd --work /tmp/fit_lvl --grid hold,alpha \\
        --start '{"hold": 1.0, "c": 47115, "stall": 12.0, "edge": 200.0}'

Objective per specimen: squared logs of synthetic / real median rows, flagged fraction and
torque-carried force; where the real root has F/T passes (LVL) also contact events and half the
log of first-to-last contact time. Prints the best parameters as JSON on the last line.
Standard library only; one generation seed (--seed), so differences under about 0.15 in a ratio
are within its noise.
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_halves(real, out):
    real = os.path.abspath(real)
    data = os.path.join(real, "data")
    if not os.path.isdir(data):
        sys.exit("%s: no data/ folder (expected the AML Robot Cutting Dataset's root)" % real)
    for half, parity in (("real_odd", 1), ("real_even", 0)):
        d = os.path.join(out, half)
        shutil.rmtree(d, ignore_errors=True)
        for cut in sorted(c for c in os.listdir(data) if re.fullmatch(r"cut_\d+", c) and os.path.isdir(os.path.join(data, c))):
            os.makedirs(os.path.join(d, "data", cut))
            os.makedirs(os.path.join(d, "ft_sensor_data", cut))
            for name in os.listdir(os.path.join(data, cut)):
                m = re.fullmatch(r"cut_\d+_(\d+)", name)
                if not m or not os.path.isdir(os.path.join(data, cut, name)) or int(m.group(1)) % 2 != parity:
                    continue
                os.symlink(os.path.join(real, "data", cut, name), os.path.join(d, "data", cut, name))
                ft = os.path.join(real, "ft_sensor_data", cut, name + ".csv")
                if os.path.exists(ft):
                    os.symlink(ft, os.path.join(d, "ft_sensor_data", cut, name + ".csv"))
        print("wrote", d)


def table(lines, head):
    k = next(i for i, l in enumerate(lines) if l.startswith(head))
    while not lines[k].startswith("|"):
        k += 1
    k += 2
    rows = []
    while k < len(lines) and lines[k].startswith("|"):
        rows.append([c.strip() for c in lines[k].strip("|").split("|")])
        k += 1
    return {int(r[0]): r for r in rows}


class Trial:
    def __init__(self, a):
        self.a = a
        self.specs = [int(x) for x in a.specimens.split(",")]

    def write(self, p, d):
        a = self.a
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(os.path.join(d, "scenarios"))
        shutil.copytree(os.path.join(ROOT, a.specimens_dir), os.path.join(d, "specimens"))
        s = open(os.path.join(ROOT, a.scenario)).read()
        s = re.sub(r'^specimens_dir = .*$', 'specimens_dir = "../specimens"', s, flags=re.M)
        s = re.sub(r'"\.\./robots/', '"%s/robots/' % ROOT, s)
        s = re.sub(r'^specimens = .*$', "specimens = [%s]" % ", ".join(map(str, self.specs)), s, count=1, flags=re.M)
        s = re.sub(r"^load_hold_share = .*\n", "", s, flags=re.M)
        s = re.sub(r"^(retry_back_off_m = .*)$", r"\1\nload_hold_share = %r" % p["hold"], s, count=1, flags=re.M)
        open(os.path.join(d, "scenarios", "fit.toml"), "w").write(s)
        f = os.path.join(d, "specimens", a.material + ".toml")
        m = open(f).read()
        c, st, e = p["c"], p["stall"], p["edge"]
        m = re.sub(r"^(speed_droop|resistance_width_exponent) = .*\n", "", m, flags=re.M)
        m = re.sub(r"^cutting_resistance_n_s_per_m2 = .*$", 'cutting_resistance_n_s_per_m2 = { dist = "normal", mean = %.1f, std = %.1f, min = %.1f }' % (c, 0.3 * c, 0.3 * c), m, flags=re.M)
        m = re.sub(r"^edge_force_n_per_m = .*$", 'edge_force_n_per_m = { dist = "uniform", min = %.1f, max = %.1f }' % (0.5 * e, 1.5 * e), m, flags=re.M)
        m = re.sub(r"^stall_force_n = .*$", 'stall_force_n = { dist = "normal", mean = %.2f, std = %.2f, min = %.2f }\nspeed_droop = %r\nresistance_width_exponent = %r' % (st, 0.15 * st, 0.4 * st, p["droop"], p["alpha"]), m, flags=re.M)
        open(f, "w").write(m)

    def score(self, p, tag):
        a = self.a
        d = os.path.join(a.work, tag)
        self.write(p, d)
        sc = os.path.join(d, "scenarios", "fit.toml")
        def run(*args):
            r = subprocess.run([a.binary, *args], capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit("cutbench %s failed:\n%s" % (args[0], r.stderr))
        run("generate", "--scenario", sc, "--out", os.path.join(d, "twin"), "--seed", str(a.seed), "--no-progress")
        run("compare", "--real", a.real, "--synthetic", os.path.join(d, "twin"), "--scenario", sc, "--out", os.path.join(d, "cmp"))
        lines = open(os.path.join(d, "cmp", "compare.md")).read().split("\n")
        ps, tf, pa = table(lines, "## Per specimen"), table(lines, "## Blade force from the joint torques"), table(lines, "## Passes")
        total, out = 0.0, {}
        def number(cell):
            try:
                v = float(cell)
            except ValueError:  # "—": a root without the statistic
                return None
            return v if v > 0 and math.isfinite(v) else None

        # A ratio that cannot be formed (a side without the statistic, a zero) costs as much as a
        # factor of e off.
        log = lambda r: math.log(r) if r else 1.0
        for s in self.specs:
            if s not in ps or s not in tf:
                sys.exit("specimen %d is not in both roots (%s)" % (s, a.real))
            rows, flags = (number(x) for x in ps[s][5].split(","))
            torque = number(tf[s][3])
            terms = [log(rows), log(flags), log(torque)]
            o = {"rows": rows, "flags": flags, "torque": torque}
            ev, fl = pa[s][2].split("/") if s in pa else ["—"], pa[s][3].split("/") if s in pa else ["—"]
            if len(ev) == 2 and number(ev[0]) and len(fl) == 2 and number(fl[0]):
                (er, es), (fr, fs) = (number(x) or 0.0 for x in ev), (number(x) or 0.0 for x in fl)
                terms += [math.log(max(es, 0.1) / er), 0.5 * math.log(max(fs, 0.1) / fr)]
                o["events"], o["first_last"] = (er, es), (fr, fs)
            total += sum(t * t for t in terms)
            out[s] = o
        shutil.rmtree(os.path.join(d, "twin"))
        return total, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--make-halves", nargs=2, metavar=("REAL", "OUT"))
    ap.add_argument("--material", help="material file stem, e.g. lvl")
    ap.add_argument("--specimens", help="its dataset specimen numbers, e.g. 1,2,3,4,5")
    ap.add_argument("--real", help="real root to fit against (e.g. the odd half)")
    ap.add_argument("--work", help="scratch folder")
    ap.add_argument("--scenario", default="scenarios/paper_twin_passes.toml")
    ap.add_argument("--specimens-dir", default="specimens/torque_level")
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "cutbench"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--grid", default="", help="extra parameters to search: hold, alpha, wide (bigger steps)")
    ap.add_argument("--start", default="{}", help="JSON overrides of the start point")
    a = ap.parse_args()
    if a.make_halves:
        make_halves(*a.make_halves)
        return
    if not (a.material and a.specimens and a.real and a.work):
        ap.error("--material, --specimens, --real and --work are needed (or --make-halves)")
    extra = a.grid.split(",")
    p = dict(hold=0.4, droop=1.0, alpha=2.0, c=47115.0, stall=12.0, edge=200.0)
    p.update(json.loads(a.start))
    grid = {"stall": [0.8, 0.9, 1.1, 1.25], "c": [0.7, 0.85, 1.2, 1.4], "edge": [0.5, 0.75, 1.5, 2.0]}
    if "wide" in extra:
        grid = {"stall": [0.7, 1.3, 1.7, 2.2], "c": [0.5, 0.7, 1.4, 2.0], "edge": [0.5, 2.0]}
    if "alpha" in extra:
        grid["alpha"] = [0.75, 1.25]
    if "hold" in extra:
        grid = {"hold": [0.4, 0.55, 0.7], **grid}
    trial = Trial(a)
    best, best_out = trial.score(p, "start")
    print("start", p, round(best, 3), flush=True)
    for r in range(a.rounds):
        for k, factors in grid.items():
            for f in factors:
                q = dict(p)
                # The hold share's values are tried as given, the others as factors.
                q[k] = f if k == "hold" else p[k] * f
                j, o = trial.score(q, "%s_%s" % (k, f))
                if j < best:
                    best, best_out, p = j, o, q
                    print(" better", k, round(q[k], 3), round(j, 3), flush=True)
        print("round", r, p, round(best, 3), flush=True)
    print(json.dumps({"params": p, "objective": best, "per_specimen": best_out}))


if __name__ == "__main__":
    sys.exit(main())
