"""The README's controller leaderboard (apps/benchmark_table.py): its formatter and findings on a
board whose answer is known, the README against the committed rows of the benchmark (on every
clone), and (slow) a sample of draws of every scenario and entry flown again against those rows."""

import re
from pathlib import Path

import pytest

from auvtrack.apps.benchmark_table import (
    findings,
    load_results,
    published_section,
    readme_leaderboard,
    section,
    write_readme,
)
from auvtrack.blocks import controller_names
from auvtrack.experiments.benchmark import METRICS
from auvtrack.experiments.benchmark.flights import Cost
from auvtrack.experiments.benchmark.published import PUBLISHED, load_published, publish, write_published
from auvtrack.experiments.benchmark.suite import (
    BENCHMARK_FACTORS,
    DEFAULT_ONLY,
    DEFAULT_RUNS,
    DEFAULT_SEED,
    REFERENCE,
    SUITE,
    _tuned_points,
    refly,
)

ROOT = Path(__file__).resolve().parent.parent
SECTION = re.compile(r"<!-- benchmark-table:[^\n]*-->\n(?P<body>.*?)\n<!-- /benchmark-table -->", re.S)
SETTINGS = {"runs": 4, "seed": 7,
            "cost": {"after_s": 10.0, "thrust_variation_weight": 0.01, "penalty": 1e4, "saturation_share": 0.5}}


def readme_section():
    m = SECTION.search((ROOT / "README.md").read_text(encoding="utf-8"))
    assert m, "README.md has no section between <!-- benchmark-table: ... --> and <!-- /benchmark-table -->"
    return m.group("body").strip()


def _entry(controller, cost, successes, diff=None, ci=None, gains="default", vs="default"):
    return {"controller": controller, "gains": gains, "n": 4, "median_cost": cost, "successes": successes,
            "vs": vs if diff is not None else None, "diff_median": diff, "diff_ci": ci}


BOARD = {
    "line": [_entry("pid", 1.0, 4, -0.5, [-0.8, -0.2]), _entry("anitsmc", 1.5, 4),
             _entry("smc", 2.0, 3, 0.4, [-0.1, 0.9])],
    "helix": [_entry("anitsmc", 0.5, 4), _entry("smc", 0.75, 4, 0.2, [0.1, 0.3]),
              _entry("pid", 3.0, 1, 2.0, [1.0, 3.0])],
}


def test_the_table_has_a_column_per_scenario_and_rows_by_mean_rank():
    lines = readme_leaderboard(BOARD, SETTINGS).split("\n")
    assert lines[0] == "| controller | line | helix |"
    # mean ranks: anitsmc (2 + 1) / 2 = 1.5, pid (1 + 3) / 2 = 2, smc (3 + 2) / 2 = 2.5
    assert lines[2:5] == ["| anitsmc | 2. 1.5 (4/4) | 1. 0.5 (4/4) |", "| pid | 1. 1 (4/4) | 3. 3 (1/4) |",
                          "| smc | 3. 2 (3/4) | 2. 0.75 (4/4) |"]
    assert "over 4 paired draws (seed 7)" in lines[-1]


def test_findings_name_the_winners_and_only_the_differences_whose_interval_excludes_zero():
    lines = findings(BOARD)
    assert lines[0] == "- line: pid wins (median cost 1); anitsmc ranks 2 of 3."
    assert lines[1] == "- helix: anitsmc wins (median cost 0.5); anitsmc ranks 1 of 3."
    assert lines[2].endswith("pid on line (-0.5 [-0.8, -0.2]).")          # smc on line: [-0.1, 0.9] holds 0
    assert lines[3] == "- Higher cost than anitsmc: smc on helix (0.2 [0.1, 0.3]); pid on helix (2 [1, 3])."


def test_findings_compare_with_the_reference_s_tuned_entry_where_it_has_one():
    board = {"line": [_entry("pid", 1.0, 4, -0.5, [-0.8, -0.2], vs="tuned"),
                      _entry("anitsmc", 1.2, 4, gains="tuned"),
                      _entry("anitsmc", 1.5, 4, 0.3, [0.1, 0.5], vs="tuned")]}
    lines = findings(board)
    assert lines[0] == "- line: pid wins (median cost 1); anitsmc (tuned) ranks 2, anitsmc ranks 3 of 3."
    assert lines[1].startswith("- Lower cost than anitsmc (tuned), draw by draw") and lines[1].endswith(
        ": pid on line (-0.5 [-0.8, -0.2]).")
    assert lines[2] == "- Higher cost than anitsmc (tuned): anitsmc on line (0.3 [0.1, 0.5])."


def test_the_text_follows_the_settings_reference_and_success_band():
    from auvtrack.experiments.benchmark import METRICS, leaderboard_markdown

    settings = {**SETTINGS, "reference": "pid", "success": {"band_m": 0.02, "by_s": 30.0}}
    assert "runs that settled within 2 cm by 30 s, over 4 paired draws" in readme_leaderboard(BOARD, settings)
    assert "runs that settled within 5 cm by 20 s" in readme_leaderboard(BOARD, SETTINGS)   # an older results.json
    body = section({"leaderboard": BOARD, "settings": settings})
    assert "- line: pid wins (median cost 1); pid ranks 1 of 3." in body and "Lower cost than pid" in body
    full = {s: [{**e, "success_ci": [0.4, 1.0], "metrics": {m: [1.0, 2.0] for m in METRICS}} for e in entries]
            for s, entries in BOARD.items()}
    md = leaderboard_markdown(full, settings)
    assert "Success: settled within 2 cm by 30 s and stayed. Δ vs pid: the median of the paired differences of " \
           "cost from pid's tuned entry" in md and "| Δ cost vs pid [95%] |" in md and "ANITSMC" not in md


def test_a_missing_or_foreign_results_file_names_the_command_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="auvtrack benchmark --out"):
        load_results(tmp_path / "results.json")
    (tmp_path / "results.json").write_text("{half")
    with pytest.raises(ValueError, match=r"results.json: not a readable JSON file .*auvtrack benchmark --out"):
        load_results(tmp_path / "results.json")
    (tmp_path / "results.json").write_text('[{"run": 1}]')
    with pytest.raises(ValueError, match="not the results.json of auvtrack benchmark"):
        load_results(tmp_path / "results.json")


def test_the_readme_leaderboard_is_what_the_committed_rows_give():
    rows, settings = load_published()
    assert readme_section() == published_section(rows, settings).strip(), (
        "README.md's leaderboard is not what the committed rows (experiments/benchmark/published) give: run "
        "`python -m auvtrack.apps.benchmark_table results/benchmark --publish` after `auvtrack benchmark --out "
        "results/benchmark`")


def test_published_rows_read_back_to_the_bit_and_publish_writes_the_readme(tmp_path):
    rows = [{"scenario": "line", "controller": "pid", "gains": "default", "draw": d, "status": "ok",
             "success": d == 0, "cost": 0.1 + d / 3, **{m: 1 / (3 + d + k) for k, m in enumerate(METRICS)}}
            for d in range(3)]
    rows[2].update(status="diverged", settle_s=float("inf"), cost=1e4)
    settings = {**SETTINGS, "runs": 3, "reference": "pid", "workers": 2, "compile_s": 1.0, "loops": 1,
                "controllers": ["pid"]}
    write_published({"rows": rows, "settings": settings, "wall_s": 12.5}, tmp_path / "run")
    back, s = load_published(tmp_path / "run")
    assert back == rows and s["wall_s"] == 12.5
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- benchmark-table: x -->\nold\n<!-- /benchmark-table -->\nrest\n")
    write_readme(published_section(back, s), readme)
    text = readme.read_text()
    assert text.startswith("intro\n<!-- benchmark-table: x -->\n| controller | line |") and text.endswith(
        "\n<!-- /benchmark-table -->\nrest\n") and (
        "3 runs flown in 12 s by 2 worker processes, 1 s of it until the loops of its 1 cases") in text
    publish(tmp_path / "run", tmp_path / "pub")
    assert load_published(tmp_path / "pub") == (back, s)
    with pytest.raises(FileNotFoundError, match="auvtrack benchmark --out DIR writes them"):
        publish(tmp_path / "nothing", tmp_path / "pub")


def _columns(text):
    """``{scenario: {controller: cell}}`` of a leaderboard table's Markdown."""
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in text.split("\n") if line.startswith("| ")]
    head, body = rows[0], rows[1:]
    return {s: {r[0]: r[k] for r in body} for k, s in enumerate(head) if k}


def test_the_column_reader_reads_the_formatter_s_table():
    cols = _columns(readme_leaderboard(BOARD, SETTINGS))
    assert cols == {"line": {"anitsmc": "2. 1.5 (4/4)", "pid": "1. 1 (4/4)", "smc": "3. 2 (3/4)"},
                    "helix": {"anitsmc": "1. 0.5 (4/4)", "pid": "3. 3 (1/4)", "smc": "2. 0.75 (4/4)"}}


@pytest.mark.slow
def test_a_sample_of_every_scenario_s_draws_flies_again_to_the_committed_rows():
    # every entry of every scenario, its first and last draw and one between, flown again as the
    # settings flew them: the same cost and success, to the bit (the compiled loop is deterministic)
    rows, settings = load_published(PUBLISHED)
    runs = settings["runs"]
    sample = sorted({0, runs // 2, runs - 1})
    entries = sorted({(r["scenario"], r["controller"], r["gains"]) for r in rows})
    assert {s for s, _, _ in entries} == set(settings["scenarios"])
    committed = {(r["scenario"], r["controller"], r["gains"], r["draw"]): r for r in rows}
    flown = refly(settings, [(s, c, g, sample) for s, c, g in entries], workers=2)
    assert len(flown) == len(entries) * len(sample)
    for r in flown:
        s, c, g = r["scenario"], r["controller"], r["gains"]
        want = committed[(s, c, g, r["draw"])]
        assert (r["cost"], r["success"], r["status"]) == (want["cost"], want["success"], want["status"]), (
            s, c, g, r["draw"], "the committed rows are not what the benchmark flies now: run `auvtrack benchmark "
            "--out results/benchmark` and `python -m auvtrack.apps.benchmark_table results/benchmark --publish`")


def test_the_published_run_is_what_the_readme_s_command_flies():
    # the README's command is `auvtrack benchmark --out results/benchmark`: the committed rows must
    # be that call's, so that a change of the suite, its draws or its cost without a republished
    # table fails here on every clone rather than drifting unnoticed
    _, settings = load_published(PUBLISHED)
    cost = Cost()
    assert settings["scenarios"] == list(SUITE)
    assert settings["controllers"] == list(controller_names()) + list(DEFAULT_ONLY)
    assert settings["only"] == {c: list(s) for c, s in DEFAULT_ONLY.items()}
    assert (settings["runs"], settings["seed"], settings["duration"]) == (DEFAULT_RUNS, DEFAULT_SEED, None)
    assert settings["factors"] == BENCHMARK_FACTORS
    assert settings["cost"] == {"after_s": cost.after_s, "thrust_variation_weight": cost.thrust_variation_weight,
                                "saturation_share": cost.saturation_share, "penalty": cost.penalty}
    assert settings["reference"] == REFERENCE
    # the tuned entries flew the points the vehicle files hold now (a re-tune written by
    # `tune-defaults --write` without a republished table fails here)
    now = _tuned_points({}, SUITE, settings["controllers"])
    assert settings["tuned"] == {s: {c: dict(p) for (s2, c), p in now.items() if s2 == s} for s in SUITE}


def test_the_readme_s_divergence_counts_are_the_committed_rows():
    # the prose under the table names how often computed torque diverges; the rows decide it
    rows, settings = load_published(PUBLISHED)
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    said = re.search(r"diverges on (\d+) of its (\d+) draws, as it does on (\d+) across the current and "
                     r"(\d+) on the line", text)
    assert said, "the README's sentence on computed torque's divergences is gone or reworded"
    diverged = {s: sum(r["controller"] == "computed_torque" and r["scenario"] == s and r["status"] == "diverged"
                       for r in rows) for s in ("line_fault", "line_current", "line")}
    assert tuple(map(int, said.groups())) == (diverged["line_fault"], settings["runs"], diverged["line_current"],
                                           diverged["line"])
