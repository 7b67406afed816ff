"""``hoist-twin table2``: CONTRACT's JSON rows, the markdown with the paper's values, figures."""

import json

from twin.io.cli import main
from twin.studies import table2


def test_table2_json_markdown_and_figures(tmp_path):
    out, md, figs = tmp_path / "t2.json", tmp_path / "t2.md", tmp_path / "figs"
    assert main(["table2", "--duration", "3", "--json", str(out), "--markdown", str(md),
                 "--figures", str(figs)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert {(r["condition"], r["controller"]) for r in rows} == {
        (k, c) for k in (1, 2, 3, 4) for c in ("pid", "afsmc", "afodst")}
    for r in rows:
        assert set(r) >= {"condition", "controller", "rms_n", "rss_n", "max_abs_n",
                          "max_ratio", "within_regulation"}
        assert r["rss_n"] > r["rms_n"] > 0 and r["max_abs_n"] >= r["rms_n"]
    text = md.read_text()
    assert "20.062" in text and "21.399" in text             # the paper's values side by side
    assert sum(line.startswith("| ") and line[2].isdigit() for line in text.splitlines()) == 12
    pngs = sorted(p.name for p in figs.glob("*.png"))
    assert len(pngs) == 5 and all((figs / p).stat().st_size > 10_000 for p in pngs)


def test_shape_summary_reads_the_rows():
    rows = [{"condition": k, "controller": c, "rms_n": k * (2 if c == "afsmc" else 1),
             "rss_n": 10.0 * k, "max_abs_n": float(k), "max_ratio": 0.01 * k,
             "within_regulation": True} for k in (1, 2, 3, 4) for c in table2.CONTROLLERS]
    s = table2.shape_summary(rows)
    assert s["afsmc_rss_growth_1_to_4"] == 4.0
    assert all(s["afodst_no_worse_than_afsmc"].values())
