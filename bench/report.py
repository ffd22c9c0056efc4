"""Turns the benchmark JSON files into bench/results/RESULTS.md and bench.png.

    python3 bench/report.py bench/results        (scripts/bench.sh runs it)
"""
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

GOALS = {"mocap": 25.0, "synthetic": 3.0, "over_floor": 0.30, "scaling": 11.0}


def release(path):
    """(3, 4, 1) for end_to_end-3.4.1.json: the releases in version order."""
    return tuple(int(x) for x in path.stem.split("-", 1)[1].split(".") if x.isdigit())


def load(folder):
    kernel = json.loads((folder / "kernel.json").read_text())
    e2e = [json.loads(p.read_text()) for p in sorted(folder.glob("end_to_end-*.json"), key=release)]
    for r in e2e:
        if not r["backend"].endswith("(native)"):        # say so wherever the release is named
            r["blender"] += f" ({r['backend']})"
    return kernel, e2e


def fmt_s(x):
    if x < 0.1:
        return f"{x * 1000:.1f} ms"
    return f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s"


def markdown(kernel, e2e, kernel_md):
    lines = ["# Benchmark results", "",
             "Measured by `scripts/bench.sh` on one machine, best of several runs; the tests never assert "
             "speed. Ratios compare runs side by side in one process.", "", "## Kernel (quatbezier)", "",
             kernel_md, "", "## End to end, in real headless Blender", ""]
    lines += ["| Blender | mocap rig: slerp_keys | nla.bake | ratio (goal 25×) | synthetic rig: slerp_keys | "
              "pure Python | ratio (goal 3×) | key-writing floor | over the floor (goal ≤ 30%) |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        m, s = r["mocap"], r["synthetic"]
        lines.append(f"| {r['blender']} | {fmt_s(m['ours_s'])} | {fmt_s(m['bake_s'])} | {m['ratio']:.1f}× | "
                     f"{fmt_s(s['ours_s'])} | {fmt_s(s['pure_python_s'])} | {s['ratio']:.2f}× | "
                     f"{fmt_s(s['floor_s'])} | {100 * s['over_floor']:.0f}% |")
    r0 = e2e[0]
    lines += ["", f"Mocap rig: {r0['mocap']['bones']} bones × {r0['mocap']['frames']} frames, "
              f"{r0['mocap']['keys_written']:,} rotation keys written (×4 channels). Synthetic rig: "
              f"{r0['synthetic']['bones']} bones × {r0['synthetic']['frames']:,} frames keyed every 10 frames, "
              f"{r0['synthetic']['keys_written']:,} keys written. nla.bake bakes rotation only on 4.x/5.x; "
              "Blender 3.4's bake cannot be limited to rotation and bakes location, rotation and scale.", "",
              "Where the time goes (seconds):", "",
              "| Blender | case | read curves | quatbezier | NumPy around it | write keys |",
              "| --- | --- | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        for case in ("mocap", "synthetic"):
            t = r[case]["timing"]
            lines.append(f"| {r['blender']} | {case} | {t['read']:.3f} | {t['native']:.3f} | {t['arrays']:.3f} | "
                         f"{t['write']:.3f} |")
    lines += ["", "Against Blender's own key I/O (the one-pipeline issue's goals): the key-writing floor "
              "(the same keys written from ready arrays), and beside it the reading floor (the source keys' "
              "frames, values, handles, interpolation and handle types read into arrays, nothing else); "
              "'ours beyond both' is what the add-on adds on top of the least any conversion reads and writes.",
              "", "| Blender | mocap: ours / writing floor (goal ≤ 2×) | reading floor | ours beyond both | "
              "50 × 10k: ours / writing floor (goal ≤ 1.25×) | reading floor | ours beyond both |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        cells = []
        for case in ("mocap", "synthetic"):
            c = r[case]
            if "read_floor_s" not in c:
                cells += ["–"] * 3
                continue
            cells += [f"{fmt_s(c['ours_s'])} / {fmt_s(c['floor_s'])} = {c['ours_s'] / c['floor_s']:.2f}×",
                      fmt_s(c["read_floor_s"]), fmt_s(c["ours_s"] - c["floor_s"] - c["read_floor_s"])]
        lines.append(f"| {r['blender']} | " + " | ".join(cells) + " |")
    reruns = [r for r in e2e if "rerun_s" in r["mocap"]]
    if reruns:
        lines += ["", "A second run over the converted mocap rig, nothing edited since (each source read back from "
                  "its record, then converted again):", "", "| Blender | first run | second run | second / first |",
                  "| --- | ---: | ---: | ---: |"]
        lines += [f"| {r['blender']} | {fmt_s(r['mocap']['ours_s'])} | {fmt_s(r['mocap']['rerun_s'])} | "
                  f"{r['mocap']['rerun_s'] / r['mocap']['ours_s']:.2f}× |" for r in reruns]
    lines += ["", "ADAPTIVE (issue 6's goals):", "",
              "| Blender | sparse tumbler at 0.1°: keys (EVERY_STEP → ADAPTIVE) | share (goal ≤ 25%) | deviation | "
              "mocap at 0.5°, source keys free: keys | share (goal ≤ 30%) | deviation (goal ≤ 0.5°) | time | "
              "vs nla.bake |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        a = r.get("adaptive")
        if not a:
            continue
        lines.append(f"| {r['blender']} | {a['sparse_every_step_keys']} → {a['sparse_adaptive_keys']} | "
                     f"{100 * a['sparse_adaptive_keys'] / a['sparse_every_step_keys']:.0f}% | "
                     f"{a['sparse_deviation_deg']:.3f}° | {a['mocap_source_keys']:,} → {a['mocap_adaptive_keys']:,} | "
                     f"{100 * a['mocap_adaptive_keys'] / a['mocap_source_keys']:.0f}% | "
                     f"{a['mocap_deviation_deg']:.3f}° | {fmt_s(a['mocap_adaptive_s'])} | "
                     f"{r['mocap']['bake_s'] / a['mocap_adaptive_s']:.2f}× |")
    lines += ["", "Each time goal as a budget, beside the least that Blender's own key writing (the same keys "
              "written from ready arrays) or ADAPTIVE's sub-frame check (the true curve at every "
              "0.05 frame, nothing else) costs on its own:", "",
              "| Blender | mocap: nla.bake / 25 | writing its keys | synthetic: pure Python / 3 | writing its keys | "
              "ADAPTIVE mocap: nla.bake / 25 | the sub-frame check alone |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        m, s, a = r["mocap"], r["synthetic"], r.get("adaptive") or {}
        budget = m["bake_s"] / GOALS["mocap"]
        lines.append(f"| {r['blender']} | {fmt_s(budget)} | {fmt_s(m['floor_s'])} | "
                     f"{fmt_s(s['pure_python_s'] / GOALS['synthetic'])} | {fmt_s(s['floor_s'])} | "
                     f"{fmt_s(budget)} | {fmt_s(a['verify_floor_s']) if a else '–'} |")
    lines += ["", "Scaling (synthetic rig; each step is 10× the work):", "",
              "| Blender | base | 10× frames | 100× frames | 10× bones | 100× bones | worst 10× step (goal ≤ 11×) |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in e2e:
        sc = {(x["kind"], x["factor"]): x for x in r["scaling"]}
        steps = [sc[("frames", 10)]["ours_s"] / sc[("base", 1)]["ours_s"],
                 sc[("frames", 100)]["ours_s"] / sc[("frames", 10)]["ours_s"],
                 sc[("bones", 10)]["ours_s"] / sc[("base", 1)]["ours_s"],
                 sc[("bones", 100)]["ours_s"] / sc[("bones", 10)]["ours_s"]]
        b = sc[("base", 1)]
        lines.append(f"| {r['blender']} | {fmt_s(b['ours_s'])} ({b['bones']} bones × {b['frames']:,}) | "
                     f"{fmt_s(sc[('frames', 10)]['ours_s'])} | {fmt_s(sc[('frames', 100)]['ours_s'])} | "
                     f"{fmt_s(sc[('bones', 10)]['ours_s'])} | {fmt_s(sc[('bones', 100)]['ours_s'])} | "
                     f"{max(steps):.1f}× |")
    lines += ["", f"Machine: {e2e[0]['machine']}; {kernel['machine']}."]
    return "\n".join(lines) + "\n"


def mocap_markdown(folder):
    """Mocap reduction against the Graph Editor's Decimate and Clean (bench/mocap.py), if measured."""
    rows = [json.loads(p.read_text()) for p in sorted(folder.glob("mocap-*.json"), key=release)]
    if not rows:
        return ""
    lines = ["", "## Motion capture reduction against Decimate and Clean (matched max error)", ""]
    for r in rows:
        lines += [f"Blender {r.get('blender', '?')}:", "", r["table"], ""]
    return "\n".join(lines)


def panel_markdown(folder):
    """The sidebar panel's and the overlay's costs (bench/panel.py), if measured."""
    rows = [json.loads(p.read_text()) for p in sorted(folder.glob("panel-*.json"), key=release)]
    if not rows:
        return ""
    lines = ["", "## The sidebar panel and the speed overlay (300-bone rig, 1,200 rotation F-curves)", "",
             "What a draw of the panel reads (`status.status_of` of the active, converted bone), the "
             "overlay's cache check (every draw) and its computation (when the curves change), medians; in "
             "a real window (Xvfb, software OpenGL) Blender's own redraw of the sidebar region with the "
             "Slerp Keys tab against its F-Curve tab, and of the Graph Editor with the overlay on against off.",
             "", "| Blender | panel reads | overlay cache check | overlay computed | sidebar redraw: Slerp Keys "
             "/ F-Curve tab | Graph Editor redraw: overlay on / off |", "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        window = (f"{r['sidebar_slerp_keys_tab_ms']:.2f} / {r['sidebar_fcurve_tab_ms']:.2f} ms "
                  f"(+{r['panel_ms']:.2f} ms)" if "panel_ms" in r else "headless")
        overlay = (f"{r['graph_overlay_on_ms']:.1f} / {r['graph_overlay_off_ms']:.1f} ms"
                   if "overlay_ms" in r else "headless")
        lines.append(f"| {r['blender']} | {r['status_of_ms']:.3f} ms | {r['overlay_cache_hit_ms']:.3f} ms | "
                     f"{r['overlay_compute_ms']:.1f} ms | {window} | {overlay} |")
    return "\n".join(lines) + "\n"


def plot(kernel, e2e, path):
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.8), gridspec_kw={"width_ratios": [1, 1.35, 1]})
    ns = kernel["ns_per_sample"]
    names = ["scipy RotationSpline", "scipy Slerp", "quatbezier bezier", "quatbezier squad", "quatbezier slerp",
             "quatbezier bezier (1 thread)", "quatbezier slerp (1 thread)"]
    ax = axes[0]
    ax.barh(names[::-1], [ns[n] for n in names[::-1]], color=["#888" if "scipy" in n else "#3a7" for n in names[::-1]])
    ax.set_xlabel("ns per sample (1,000 keys, 1,000,000 samples)")
    ax.set_title("Kernel: quatbezier vs scipy")
    ax = axes[1]
    labels, ours, others = [], [], []
    for r in e2e:
        v = r["blender"].split()[0]
        labels += [f"mocap\n{v}", f"synthetic\n{v}"]
        ours += [r["mocap"]["ours_s"], r["synthetic"]["ours_s"]]
        others += [r["mocap"]["bake_s"], r["synthetic"]["pure_python_s"]]
    x = range(len(labels))
    ax.bar([i - 0.2 for i in x], ours, 0.4, label="anim.slerp_keys", color="#3a7")
    ax.bar([i + 0.2 for i in x], others, 0.4, label="nla.bake (mocap) / pure Python (synthetic)", color="#888")
    ax.set_xticks(list(x), labels, fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(min(ours + others) / 2, max(ours + others) * 12)     # room above the bars for the legend
    ax.set_ylabel("seconds (log)")
    ax.set_title("End to end in Blender")
    ax.legend(fontsize=7, loc="upper left", ncol=2, framealpha=0.9)
    ax = axes[2]
    for r in e2e:
        for kind, style in (("frames", "-o"), ("bones", "--s")):
            rows = [x for x in r["scaling"] if x["kind"] in ("base", kind)]
            ax.loglog([x["factor"] for x in rows], [x["ours_s"] for x in rows], style,
                      label=f"{r['blender'].split()[0]}: ×{kind}")
    ax.loglog([1, 100], [e2e[0]["scaling"][0]["ours_s"], 100 * e2e[0]["scaling"][0]["ours_s"]], ":", color="k",
              label="linear")
    ax.set_xlabel("work (× base)")
    ax.set_ylabel("seconds")
    ax.set_title("Scaling")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(folder):
    folder = pathlib.Path(folder)
    kernel, e2e = load(folder)
    kernel_md = (folder / "kernel.md").read_text().strip()
    (folder / "RESULTS.md").write_text(markdown(kernel, e2e, kernel_md) + panel_markdown(folder) +
                                       mocap_markdown(folder))
    plot(kernel, e2e, folder / "bench.png")
    print(f"wrote {folder / 'RESULTS.md'} and {folder / 'bench.png'}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent / "results")
