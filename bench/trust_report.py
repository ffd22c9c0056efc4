"""bench/results/TRUST.md from the JSON bench/trust.py wrote: each case,
before (the previous release of the add-on) and after, per Blender.

    python3 bench/trust_report.py
"""
import json
import pathlib

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def fmt(v, unit):
    if unit == "keys" or (unit == "" and v in (0, 1)):
        return f"{v:.0f}"
    return "0" if v == 0 else f"{v:.3g}"


def main():
    out = ["# What a conversion keeps: before and after", "",
           "Written by `bench/trust_report.py` from `bench/trust.py`'s runs: the same scenes converted by the",
           "previous release (before) and by this one (after), measured on Blender's own playback every",
           "0.05 frame against the motion before the run. Degrees, or degrees per frame.", ""]
    for after in sorted(RESULTS.glob("trust-*.json")):
        if after.stem.endswith("-before"):
            continue
        before = after.with_name(after.stem + "-before.json")
        a = json.loads(after.read_text())
        b = json.loads(before.read_text()) if before.is_file() else {"rows": []}
        old = {r["case"]: r for r in b["rows"]}
        out += [f"## Blender {a['blender']}", "", "| case | before | after | unit | after: note |",
                "| --- | ---: | ---: | --- | --- |"]
        for r in a["rows"]:
            o = old.get(r["case"])
            if o is None and "walk cycle" in r["case"]:
                o = next((x for x in b["rows"] if "walk cycle" in x["case"]), None)
            was = ("refused" if o and "refused" in o["case"] else fmt(o["value"], o["unit"])) if o else "-"
            out.append(f"| {r['case']} | {was} | {fmt(r['value'], r['unit'])} | {r['unit']} | {r['note']} |")
        out.append("")
    (RESULTS / "TRUST.md").write_text("\n".join(out))
    print("\n".join(out))


if __name__ == "__main__":
    main()
