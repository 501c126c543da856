"""The README and docs/ stay true: the commands, options and config presets they name exist, their relative links
resolve, and the checkout stays lean (tracked run files only in the folders that runs/KEEP lists, the tree <= 15 MB)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import typer

from asnmpc.cli import app

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "asnmpc" / "agents").glob("*/README.md"))]
COMMAND_PAGES = [ROOT / "README.md", ROOT / "docs" / "usage.md"]
TREE_LIMIT_BYTES = 15 * 1024 * 1024


def _cli():
    """The CLI as Typer builds it for --help (a group of commands, each with its params)."""
    return typer.main.get_command(app)


def _options(command) -> set[str]:
    """The options a command's --help lists (--help itself included)."""
    return {"--help", *(o for p in command.params for o in (*p.opts, *p.secondary_opts))}


def _code(text: str) -> list[str]:
    """The page's code: inline spans and the lines of fenced blocks, with continuation lines joined."""
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
    lines = [line for b in blocks for line in b.replace("\\\n", " ").splitlines()]
    inline = re.findall(r"`([^`\n]+)`", re.sub(r"```.*?```", "", text, flags=re.S))
    return lines + inline


def invocations(text: str) -> list[tuple[list[str], list[str]]]:
    """Each ``asnmpc ...`` invocation in the page's code as (command path, options named)."""
    group = _cli()
    found = []
    for snippet in _code(text):
        for call in re.findall(r"\basnmpc((?: [^#;&|`]*)?)", snippet):
            words = call.split()
            path, command = [], group
            while words and hasattr(command, "commands") and re.fullmatch(r"[a-z][a-z-]*", words[0]):
                if words[0] not in command.commands:
                    break
                path.append(words.pop(0))
                command = command.commands[path[-1]]
            found.append((path, [w.split("=")[0] for w in words if re.fullmatch(r"--[a-z][a-z0-9-]*(=.*)?", w)]))
    return found


@pytest.mark.parametrize("page", COMMAND_PAGES, ids=lambda p: p.name)
def test_every_command_and_option_named_exists(page):
    group, missing, named = _cli(), [], 0
    for snippet in _code(page.read_text()):
        for word in re.findall(r"\basnmpc ([a-z][a-z-]+)", snippet):
            if word not in group.commands and word not in {"agents", "tracks"}:
                missing.append(f"command {word}")
    for path, options in invocations(page.read_text()):
        command = group
        for name in path:
            command = command.commands[name]
        named += len(options)
        missing += [f"asnmpc {' '.join(path)} {o}" for o in options if o not in _options(command)]
    assert named > 10, "the page names options; the parser found too few"
    assert not missing, f"{page.name} names what the CLI lacks: {sorted(set(missing))}"


def test_the_option_check_catches_a_missing_option():
    (path, options), = invocations("`asnmpc eval --track modena --no-such-option`")
    assert path == ["eval"] and options == ["--track", "--no-such-option"]
    assert "--no-such-option" not in _options(_cli().commands["eval"])


def config_table(text: str) -> dict[str, list[str]]:
    """The presets that a page's config-group table lists: {group: [preset, ...]} (only names that look like presets)."""
    table = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and re.fullmatch(r"`[a-z_]+`", cells[0]):
            table[cells[0].strip("`")] = re.findall(r"`([a-z0-9][a-z0-9-]*)`", cells[1])
    return table


@pytest.mark.parametrize("page", COMMAND_PAGES, ids=lambda p: p.name)
def test_every_config_group_and_preset_listed_exists(page):
    text = page.read_text()
    section = text[text.index("## Config groups"):]
    table = config_table(section[:section.index("\n## ", 3)] if "\n## " in section[3:] else section)
    assert len(table) >= 8, f"{page.name}: the config-group table was not found"
    missing = [f"{g}/{p}" for g, presets in table.items() for p in presets if not (ROOT / "conf" / g / f"{p}.yaml").is_file()]
    groups = [g for g in table if not (ROOT / "conf" / g).is_dir()]
    assert not groups and not missing, f"{page.name} lists groups {groups} and presets {missing} that conf/ lacks"


def slug(heading: str) -> str:
    """The anchor a code host gives a Markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {slug(h) for h in re.findall(r"^#+ (.+)$", text, flags=re.M)}


def broken_links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://|mailto:", target):
            continue
        file, _, anchor = target.partition("#")
        dest = (page.parent / file).resolve() if file else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(target)
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    assert not broken_links(page), f"{page.relative_to(ROOT)}: broken links {broken_links(page)}"


def test_the_link_check_catches_a_broken_file_and_anchor(tmp_path):
    (tmp_path / "b.md").write_text("# A heading, with `code`\n")
    page = tmp_path / "a.md"
    page.write_text("[ok](b.md#a-heading-with-code) [gone](c.md) [no anchor](b.md#other) [web](https://example.org/x)\n")
    assert broken_links(page) == ["c.md", "b.md#other"]


def _tracked() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the lean-checkout checks need git")
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [p for p in out.split("\0") if p]


def kept_folders() -> list[str]:
    lines = (ROOT / "runs" / "KEEP").read_text().splitlines()
    return [line.split()[0].strip("/") for line in lines if line.strip() and not line.startswith("#")]


def test_tracked_run_files_belong_to_a_kept_folder():
    kept = kept_folders()
    stray = [p for p in _tracked() if p.startswith("runs/") and p not in ("runs/README.md", "runs/KEEP")
             and not any(p.startswith(f"runs/{k}/") for k in kept)]
    assert not stray, f"tracked under runs/ but in no folder of runs/KEEP: {stray[:5]} ({len(stray)} in all)"
    assert all((ROOT / "runs" / k).is_dir() for k in kept), "runs/KEEP lists a folder that is not there"


def test_the_tracked_tree_is_at_most_15_mb():
    size = sum((ROOT / p).stat().st_size for p in _tracked() if (ROOT / p).is_file())
    assert size <= TREE_LIMIT_BYTES, f"the tracked tree is {size / 2**20:.1f} MB (at most 15 MB)"
