"""Where ``generate`` writes, and what it may replace (issue 11, items 2-4).

The rule under test (codegen/generate.py, write_tree; pneucascade/commands/generate.py): an
output folder is replaced only when it is new, empty or holds nothing but a previous generation,
i.e. every entry is a file listed, with its sha256, in the folder's manifest.json. Anything else
is refused with one line and exit 2, and nothing is written. ``--out DIR`` is always the output
folder itself and needs a CONFIG. Without ``--out`` a shipped config goes to the repository's
generated/NAME and any other config to generated/NAME beside the config file.

The unit tests drive ``write_tree`` with small fake generations (no synthesis); the CLI tests
run the real command a few times.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from pneucascade.codegen.generate import NotOurFolderError, previous_generation, write_tree
from pneucascade.errors import ConfigError

from conftest import CONFIGS, REPO, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


def fake_generation(name: str, text: str = "int x;\n") -> dict[str, str]:
    """A minimal generation: two sources and a manifest listing them with their sha256."""
    files = {f"{name}.c": text, f"{name}.h": f"/* {name} */\n"}
    manifest = {"name": name, "tool_version": "test",
                "files": [{"name": n, "sha256": hashlib.sha256(t.encode()).hexdigest()} for n, t in files.items()]}
    return {**files, "manifest.json": json.dumps(manifest) + "\n"}


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_new_folder_and_parents_are_created(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "gen"
    write_tree(out, fake_generation("ax"))
    assert listing(out) == ["ax.c", "ax.h", "manifest.json"]
    assert listing(tmp_path / "a" / "b") == ["gen"]  # no temporary folder left beside it


def test_previous_generation_is_replaced_and_its_stale_files_removed(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    write_tree(out, fake_generation("old"))
    write_tree(out, fake_generation("new", "int y;\n"))
    # old.c and old.h were pneucascade's (in the old manifest): they go; nothing else is left
    assert listing(out) == ["manifest.json", "new.c", "new.h"]
    assert (out / "new.c").read_text() == "int y;\n"
    assert json.loads((out / "manifest.json").read_text())["name"] == "new"


def test_empty_existing_folder_is_filled(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    out.mkdir()
    write_tree(out, fake_generation("ax"))
    assert listing(out) == ["ax.c", "ax.h", "manifest.json"]


@pytest.mark.parametrize("intruder", ["main.c", "notes/"])
def test_folder_with_a_foreign_file_is_refused_and_untouched(tmp_path: Path, intruder: str) -> None:
    out = tmp_path / "src"
    write_tree(out, fake_generation("ax"))
    if intruder.endswith("/"):
        (out / intruder).mkdir()
        (out / intruder / "keep.txt").write_text("mine\n")
    else:
        (out / intruder).write_text("int main(void) { return 0; }\n")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(NotOurFolderError, match=intruder.rstrip("/")):
        write_tree(out, fake_generation("ax", "int changed;\n"))
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert listing(tmp_path) == ["src"]


def test_edited_generated_file_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    write_tree(out, fake_generation("ax"))
    (out / "ax.c").write_text("int x; /* my fix */\n")
    assert previous_generation(out) is None
    with pytest.raises(NotOurFolderError, match="changed since it was generated"):
        write_tree(out, fake_generation("ax"))
    assert (out / "ax.c").read_text() == "int x; /* my fix */\n"


def test_folder_without_manifest_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    out.mkdir()
    (out / "ax.c").write_text("int x;\n")   # looks generated, but no manifest says so
    with pytest.raises(NotOurFolderError):
        write_tree(out, fake_generation("ax"))
    assert listing(out) == ["ax.c"]


def test_out_is_a_file(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("keep\n")
    with pytest.raises(ConfigError, match="existing file"):
        write_tree(f, fake_generation("ax"))
    assert f.read_text() == "keep\n"


def test_current_folder_works_in_place(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``--out .`` cannot be renamed (EBUSY for a mount point or the cwd): write_tree replaces
    the files in place instead."""
    monkeypatch.chdir(tmp_path)
    write_tree(Path("."), fake_generation("ax"))
    write_tree(Path("."), fake_generation("ax", "int z;\n"))
    assert listing(tmp_path) == ["ax.c", "ax.h", "manifest.json"]
    assert (tmp_path / "ax.c").read_text() == "int z;\n"


# ---- the command line ------------------------------------------------------------------------


def assert_refused(proc, *fragments: str) -> None:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == ""
    for frag in fragments:
        assert frag in lines[0], (frag, lines[0])


def test_cli_out_with_a_users_main_c_is_refused(tmp_path: Path) -> None:
    """The reported loss: ``generate CFG --out src`` in a firmware project deleted src/main.c."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "main.c").write_text("int main(void) { return 0; }\n")
    assert_refused(run_cli("generate", RODLESS, "--out", src), "--out", "main.c", "did not write")
    assert listing(src) == ["main.c"] and listing(tmp_path) == ["src"]


def test_cli_out_dot(tmp_path: Path) -> None:
    """``--out .`` in an empty folder generates there, twice; with a user's file it is refused."""
    work = tmp_path / "fw"
    work.mkdir()
    for _ in range(2):
        proc = run_cli("generate", RODLESS, "--out", ".", cwd=work)
        assert proc.returncode == 0, proc.stderr
    assert "manifest.json" in listing(work) and "paper_rodless.c" in listing(work)
    assert not [n for n in listing(work) if n.startswith(".")]  # no temporary folder left
    (work / "main.c").write_text("int main(void) { return 0; }\n")
    assert_refused(run_cli("generate", RODLESS, "--out", ".", cwd=work), "--out", "main.c")
    assert (work / "main.c").read_text() == "int main(void) { return 0; }\n"


def test_cli_config_outside_the_repository_defaults_beside_it(tmp_path: Path) -> None:
    """A config outside the repository writes generated/NAME beside the config file, whatever the
    current folder; the repository's generated/ is not touched."""
    cfg_dir, elsewhere = tmp_path / "axis", tmp_path / "elsewhere"
    cfg_dir.mkdir()
    elsewhere.mkdir()
    text = RODLESS.read_text().replace('name = "paper_rodless"', 'name = "my_axis"', 1)
    assert 'name = "my_axis"' in text
    (cfg_dir / "my_axis.toml").write_text(text)
    proc = run_cli("generate", cfg_dir / "my_axis.toml", cwd=elsewhere)
    assert proc.returncode == 0, proc.stderr
    assert (cfg_dir / "generated" / "my_axis" / "my_axis.c").is_file()
    assert listing(elsewhere) == []
    assert not (REPO / "generated" / "my_axis").exists()
    # --check compares with the same default folder
    assert run_cli("generate", cfg_dir / "my_axis.toml", "--check", cwd=elsewhere).returncode == 0


def test_cli_shipped_config_defaults_to_the_repositorys_generated(tmp_path: Path) -> None:
    from pneucascade.commands.generate import GENERATED, default_out_dir

    assert default_out_dir(RODLESS, "paper_rodless") == GENERATED / "paper_rodless"
    assert GENERATED == REPO / "generated"
    copy = tmp_path / "paper_rodless.toml"
    shutil.copy(RODLESS, copy)
    assert default_out_dir(copy, "paper_rodless") == tmp_path / "generated" / "paper_rodless"


def test_cli_help_states_the_meaning_of_out() -> None:
    proc = run_cli("generate", "--help")
    text = " ".join(proc.stdout.split())
    assert "receives NAME.h" in text and "needs a CONFIG" in text and "previous generation" in text
