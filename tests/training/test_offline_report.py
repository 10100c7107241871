"""The offline section of the benchmark tables (training.offline_report): written from the offline CSV, replaced
in place, kept when the benchmark rewrites its table."""

from __future__ import annotations

import csv
import math

import pytest

from training import offline_report as rep
from training.offline import DEFAULTS

ROWS = [{"algo": rep.BEHAVIOUR, "S": 0.74, "S_std": 0.12, "S_per_seed": "", "shipped_seed": "", "validation_S": "",
         "us_per_decision": math.nan},
        {"algo": rep.EXPERT, "S": 1.0, "S_std": 0.0, "S_per_seed": "", "shipped_seed": "", "validation_S": "",
         "us_per_decision": 4183.2},
        {"algo": "distill", "S": 0.9996, "S_std": 0.0001, "S_per_seed": "1.000 0.999", "shipped_seed": 0,
         "validation_S": "1.000 0.999", "us_per_decision": 8.4}]
TABLE = "**X-v0** table\n\n| algo | S |\n|---|---|\n| pd | 1.000 |\n"


def _csv(path, rows):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, list(rep.COLUMNS))
        w.writeheader()
        w.writerows(rows)


def test_the_section_is_written_from_the_csv_and_replaced_in_place(tmp_path):
    """write_section appends the rows of <offline>/<id>.csv to <bench>/<id>.md between the markers, leaves the
    table above unchanged, and a second write with other rows replaces the section rather than adding one."""
    (tmp_path / "off").mkdir()
    (tmp_path / "bench").mkdir()
    _csv(tmp_path / "off" / "X-v0.csv", ROWS)
    table = tmp_path / "bench" / "X-v0.md"
    table.write_text(TABLE)
    rep.write_section("X-v0", tmp_path / "off", tmp_path / "bench", DEFAULTS)
    text = table.read_text()
    assert text.startswith(TABLE) and text.count(rep.SECTION_BEGIN) == 1 and text.rstrip().endswith(rep.SECTION_END)
    assert "| medium (behaviour) | medium | 0.740 ± 0.120 |" in text
    assert "| mpc (expert) | expert | 1.000 ± 0.000 |  |  |  | 4183 |" in text
    assert "| distill | expert | 1.000 ± 0.000 | 1.000 0.999 | 1.000 0.999 | 0 | 8 |" in text
    _csv(tmp_path / "off" / "X-v0.csv", [{**ROWS[0], "S": 0.5}])
    rep.write_section("X-v0", tmp_path / "off", tmp_path / "bench", DEFAULTS)
    again = table.read_text()
    assert again.startswith(TABLE) and again.count(rep.SECTION_BEGIN) == 1
    assert "| medium (behaviour) | medium | 0.500 ± 0.120 |" in again and "| distill |" not in again


def test_the_benchmark_keeps_the_section_and_missing_inputs_are_named(tmp_path):
    """keep_section carries the section of the old table into the rewritten one (text after it kept too); no
    section or no old table leaves the new one as it is; a missing CSV names the command, and a table without an
    end marker is refused."""
    old, new = tmp_path / "old.md", tmp_path / "new.md"
    block = rep.section("X-v0", ROWS, DEFAULTS)
    old.write_text(rep.put_section(TABLE, block))
    new.write_text(TABLE.replace("1.000", "0.999"))
    rep.keep_section(old, new)
    assert new.read_text() == rep.put_section(TABLE.replace("1.000", "0.999"), block)
    fresh = tmp_path / "fresh.md"
    fresh.write_text(TABLE)
    rep.keep_section(tmp_path / "absent.md", fresh)
    old.write_text(TABLE)
    rep.keep_section(old, fresh)
    assert fresh.read_text() == TABLE
    assert rep.put_section(rep.put_section(TABLE, block), "") == TABLE
    (tmp_path / "X-v0.md").write_text(TABLE)
    with pytest.raises(FileNotFoundError, match="python -m training.offline --env X-v0"):
        rep.write_section("X-v0", tmp_path / "none", tmp_path, DEFAULTS)
    assert (tmp_path / "X-v0.md").read_text() == TABLE
    with pytest.raises(ValueError, match="no end marker"):
        rep.put_section(TABLE + rep.SECTION_BEGIN + "\n", block)


def test_the_summary_has_a_row_per_id_with_a_table(tmp_path):
    """write_summary gives one row per id that has an offline CSV (linked to its table), the S of each policy as
    the CSV has it, and the MPC's microseconds per decision over the distilled MPC's; an id without a CSV has
    no row."""
    _csv(tmp_path / "X-v0.csv", ROWS)
    text = rep.write_summary(tmp_path, ["X-v0", "Y-v0"]).read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| [`")]
    assert rows == ["| [`X-v0`](X-v0.md) | 0.740 ± 0.120 |  |  | 1.000 ± 0.000 | 1.000 ± 0.000 | 4183 | 8 | 498 |"]
    assert "python -m training.offline --env all --sections" in text


def test_the_sections_command_rewrites_from_the_csvs_and_names_a_missing_one(tmp_path, capsys):
    """``python -m training.offline --env ID --sections`` trains nothing: it puts the CSV's rows in the benchmark
    table and writes the summary; an id without an offline CSV exits with status 2 and names the command, leaving
    the table as it was."""
    from training.offline import main

    env_id = "FracVarOrderOscillator-v0"
    (tmp_path / "off").mkdir()
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / f"{env_id}.md").write_text(TABLE)
    argv = ["--env", env_id, "--sections", "--out", str(tmp_path / "off"), "--benchmark-dir", str(tmp_path / "bench")]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and f"python -m training.offline --env {env_id}" in capsys.readouterr().err
    assert (tmp_path / "bench" / f"{env_id}.md").read_text() == TABLE
    _csv(tmp_path / "off" / f"{env_id}.csv", ROWS)
    main(argv)
    assert "| distill | expert |" in (tmp_path / "bench" / f"{env_id}.md").read_text()
    assert f"| [`{env_id}`]({env_id}.md) |" in (tmp_path / "off" / "README.md").read_text()
