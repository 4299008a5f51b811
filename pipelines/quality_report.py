"""Tables of pipelines/quality_report.sh: reads its OUT_DIR, prints markdown on stdout."""
import json
import sys

JOINTS = ["pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
          "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
          "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
          "left_wrist", "right_wrist"]


def lines(path):
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


def mean(v):
    return sum(v) / len(v) if v else float("nan")


def main(out):
    fams = [l.strip() for l in open(f"{out}/families.txt") if l.strip()]
    dec, proj = lines(f"{out}/bones_decoded.jsonl"), lines(f"{out}/bones_projected.jsonl")
    given, recomp = lines(f"{out}/feet_given.jsonl"), lines(f"{out}/feet_recomputed.jsonl")
    n = len(fams)
    assert len(dec) == len(proj) == len(given) == len(recomp) == n, "record counts differ"

    print(f"Bone-length spread, std / mean of each bone's length over a motion's frames ({n} motions)\n")
    print("| | mean over bones and motions | worst bone (mean over motions) | largest of any bone in any motion |")
    print("|---|---|---|---|")
    for label, rows in (("decoded (`--bone-lengths off`)", dec), ("projected (`--bone-lengths clip`)", proj)):
        per_bone = [mean([r["bone_cv"][j] for r in rows]) for j in range(len(JOINTS))]
        wb = max(range(1, len(JOINTS)), key=lambda j: per_bone[j])
        worst = max(rows, key=lambda r: r["bone_cv_worst"])
        print(f"| {label} | {mean([r['bone_cv_mean'] for r in rows]):.4f} | {per_bone[wb]:.4f} "
              f"({JOINTS[wb]}) | {worst['bone_cv_worst']:.4f} ({worst['bone_worst']}) |")
    per_bone = [mean([r["bone_cv"][j] for r in dec]) for j in range(len(JOINTS))]
    top = sorted(range(1, len(JOINTS)), key=lambda j: -per_bone[j])[:6]
    print("\nDecoded, the six bones that stretch most (mean std / mean over motions): " +
          ", ".join(f"{JOINTS[j]} {per_bone[j]:.4f}" for j in top) + "\n")

    print("Foot skating, cm/s: mean horizontal speed of the foot joints over the foot-frames labelled in contact\n")
    print("| family | n | features' contacts: decoded | cleaned | relabelled | recomputed contacts: decoded | cleaned |")
    print("|---|---|---|---|---|---|---|")
    order = []
    for f in fams:
        if f not in order:
            order.append(f)
    tot = {k: [] for k in ("a", "b", "rel", "c", "d")}
    for f in order + ["all"]:
        idx = [i for i, g in enumerate(fams) if g == f or f == "all"]
        a = [given[i]["meta"]["foot_skating"]["before_cm_s"] for i in idx]
        b = [given[i]["meta"]["foot_skating"]["after_cm_s"] for i in idx]
        rel = [recomp[i]["meta"]["foot_skating"]["relabelled"] / (4.0 * recomp[i]["n_frames"]) for i in idx]
        c = [recomp[i]["meta"]["foot_skating"]["before_cm_s"] for i in idx]
        d = [recomp[i]["meta"]["foot_skating"]["after_cm_s"] for i in idx]
        name = "**all**" if f == "all" else f
        print(f"| {name} | {len(idx)} | {mean(a):.1f} | {mean(b):.1f} | {100 * mean(rel):.0f}% | "
              f"{mean(c):.1f} | {mean(d):.1f} |")

    root = lines(f"{out}/root.jsonl")
    assert len(root) == n, "record counts differ"
    print("\nRoot rise (`motion-info --root`, projected joints): the pelvis above its standing height "
          "(90th percentile over the feet-down frames); a jump needs >= 0.10 m for >= 3 frames\n")
    print("| family | n | highest rise (m), mean | highest rise, max | motions with >= 3 frames >= 0.10 m | "
          "frames with every foot over 5 cm above its lowest, mean |")
    print("|---|---|---|---|---|---|")
    for f in order + ["all"]:
        idx = [i for i, g in enumerate(fams) if g == f or f == "all"]
        rise = [root[i]["root_rise_max_m"] for i in idx]
        fly = sum(1 for i in idx if root[i]["root_rise_longest"] >= 3)
        air = [root[i]["airborne_frames"] for i in idx]
        name = "**all**" if f == "all" else f
        print(f"| {name} | {len(idx)} | {mean(rise):.3f} | {max(rise):.3f} | {fly} of {len(idx)} | {mean(air):.1f} |")


if __name__ == "__main__":
    main(sys.argv[1])
