"""The documentation holds together: README.md is the entry page (at most 250 lines), every relative
link and image in README.md and doc/*.md resolves to a file or folder of the repository (and a
`#anchor` to a heading of the target, by GitHub's anchor rules), every doc page is listed in
doc/README.md, and wherever CMU data is mentioned its acknowledgement is there.

Pure Python, no ROS: it reads the Markdown files only."""
import pathlib
import re
import unicodedata
import urllib.parse

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
DOC = REPO / "doc"
README_MAX_LINES = 250
CMU_ACK = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
           "The database was created with funding from NSF EIA-0196217.")


def pages():
    """README.md and every doc/*.md (doc/README.md included), sorted."""
    return [REPO / "README.md"] + sorted(DOC.glob("*.md"))


def rel(path, root=REPO):
    return path.relative_to(root).as_posix()


# --- Markdown, as far as links and headings need it --------------------------------------------

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
INLINE_CODE = re.compile(r"(`+)(.+?)\1")
# [text](target "title") and ![alt](target): the target up to whitespace or ')', or in <...>.
INLINE_LINK = re.compile(r"!?\[(?P<text>(?:[^\[\]]|\[[^\]]*\])*)\]\(\s*(?:<(?P<angle>[^>]*)>|(?P<bare>[^\s)]*))"
                         r"(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
REF_DEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(?P<target>[^\s>]+)>?")
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(?P<text>.*?)(?:\s+#+)?\s*$")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


def prose_lines(text):
    """(line number, line) outside fenced and indented code blocks."""
    fence = None
    prev_blank = True
    in_indented = False
    for n, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if fence:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = None
            continue
        if m:
            fence = m.group(1)
            continue
        blank = not line.strip()
        # An indented code block starts after a blank line (not inside a list item's text).
        if line.startswith("    ") and (prev_blank or in_indented) and not blank:
            in_indented = True
            prev_blank = False
            continue
        if not blank:
            in_indented = False
        prev_blank = blank
        yield n, line


def links(text):
    """(line number, target) of every inline link, image and reference definition."""
    for n, line in prose_lines(text):
        if m := REF_DEF.match(line):
            yield n, m.group("target")
            continue
        code_free = INLINE_CODE.sub(lambda m: " " * len(m.group(0)), line)
        for m in INLINE_LINK.finditer(code_free):
            target = m.group("angle") if m.group("angle") is not None else m.group("bare")
            yield n, target


def heading_text(raw):
    """The text GitHub renders for a heading line's inline Markdown."""
    t = INLINE_CODE.sub(lambda m: m.group(2), raw)
    t = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", t)          # links and images: their text
    t = re.sub(r"<[^>]+>", "", t)                              # inline HTML tags
    t = re.sub(r"(\*\*|__|\*|(?<!\w)_|_(?!\w)|~~)", "", t)     # emphasis markers (not intraword _)
    return t


def slug(text):
    """GitHub's heading anchor (github-slugger): lower case, drop every character that is not a
    letter, digit, mark, '_', '-' or space, spaces -> '-'."""
    out = []
    for ch in heading_text(text).strip().lower():
        cat = unicodedata.category(ch)
        if ch in "-_" or ch == " " or cat[0] in "LNM":
            out.append("-" if ch == " " else ch)
    return "".join(out)


def anchors(path):
    """Every anchor of a Markdown file's headings; repeated headings get -1, -2, ... like GitHub."""
    seen, result = {}, set()
    for _, line in prose_lines(path.read_text(encoding="utf-8")):
        if m := HEADING.match(line):
            base = slug(m.group("text"))
            k = seen.get(base, 0)
            seen[base] = k + 1
            result.add(base if k == 0 else f"{base}-{k}")
    return result


def broken_links(path, root=REPO):
    """'file:line: message' for every relative link of ``path`` that does not resolve inside
    the repository ``root``."""
    problems = []
    for n, target in links(path.read_text(encoding="utf-8")):
        where = f"{rel(path, root)}:{n}: link '{target}'"
        if not target:
            problems.append(f"{where}: empty target")
            continue
        if SCHEME.match(target) or target.startswith("//"):
            continue                                           # http:, https:, mailto: ...
        file_part, _, anchor = target.partition("#")
        file_part = urllib.parse.unquote(file_part.split("?")[0])
        if file_part.startswith("/"):
            problems.append(f"{where}: absolute path (GitHub resolves it from the site root): "
                            "make it relative")
            continue
        dest = (path.parent / file_part).resolve() if file_part else path
        try:
            dest.relative_to(root)
        except ValueError:
            problems.append(f"{where}: resolves outside the repository ({dest})")
            continue
        if not dest.exists():
            problems.append(f"{where}: no such file or folder {rel(dest, root)}")
            continue
        if anchor:
            if dest.is_dir() or dest.suffix.lower() != ".md":
                problems.append(f"{where}: an anchor into a file that is not Markdown")
            elif urllib.parse.unquote(anchor).lower() not in anchors(dest):
                problems.append(f"{where}: no heading '#{anchor}' in {rel(dest, root)} "
                                f"(its anchors: {', '.join(sorted(anchors(dest)))})")
    return problems


# --- the tests -----------------------------------------------------------------------------------

def test_readme_is_an_entry_page():
    n = len((REPO / "README.md").read_text(encoding="utf-8").splitlines())
    assert n <= README_MAX_LINES, (f"README.md: {n} lines, at most {README_MAX_LINES}: move "
                                   "details into a doc/ page and link it")


@pytest.mark.parametrize("page", pages(), ids=rel)
def test_every_relative_link_resolves(page):
    problems = broken_links(page)
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_every_doc_page_is_listed_in_the_index():
    index = DOC / "README.md"
    listed = {(index.parent / urllib.parse.unquote(t.partition("#")[0])).resolve()
              for _, t in links(index.read_text(encoding="utf-8")) if not SCHEME.match(t)}
    missing = [rel(p) for p in sorted(DOC.glob("*.md")) if p != index and p.resolve() not in listed]
    assert not missing, f"{rel(index)} does not link: {', '.join(missing)}"


@pytest.mark.parametrize("page", pages(), ids=rel)
def test_cmu_data_carries_its_acknowledgement(page):
    text = page.read_text(encoding="utf-8")
    if re.search(r"\bCMU\b", text):
        flat = " ".join(text.split())
        line = next(n for n, l in enumerate(text.splitlines(), 1) if re.search(r"\bCMU\b", l))
        assert CMU_ACK in flat, (f"{rel(page)}:{line}: mentions CMU data without its acknowledgement "
                                 f"(/work/shared/README.md asks for it): \"{CMU_ACK}\"")


def test_the_readme_keeps_the_nuisi_licence():
    text = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    assert re.search(r"NuiSI.{0,80}AGPL-3\.0", text), "README.md: the NuiSI AGPL-3.0 note is missing"


# --- the checker itself, on small pages in a temporary folder -------------------------------------

def test_the_checker_names_file_line_and_link(tmp_path):
    (tmp_path / "doc").mkdir()
    (tmp_path / "doc" / "a.md").write_text("# Où est `x_y`? Le *test*\n\n## Twice\n\n## Twice\n")
    page = tmp_path / "README.md"
    page.write_text(
        "# Title\n\n"
        "[ok](doc/a.md) [ok](doc/a.md#où-est-x_y-le-test) [ok](doc/a.md#twice-1) ![img](doc/)\n"
        "[missing](doc/b.md)\n"
        "[bad anchor](doc/a.md#twice-2) [self](#title) [self bad](#nope)\n"
        "`[in code](nowhere.md)` [web](https://example.com/x.md)\n"
        "\n    [indented code](nowhere.md)\n\n"
        "```\n[fenced](nowhere.md)\n```\n"
        "[outside](../elsewhere.md) [abs](/doc/a.md)\n"
        "[ref]: doc/c.md\n")
    problems = broken_links(page, root=tmp_path)
    assert [p.split(": ")[0] for p in problems] == [
        "README.md:4", "README.md:5", "README.md:5", "README.md:13", "README.md:13", "README.md:14"]
    assert "link 'doc/b.md': no such file or folder doc/b.md" in problems[0]
    assert "no heading '#twice-2' in doc/a.md" in problems[1]
    assert "link '#nope'" in problems[2]
    assert "outside the repository" in problems[3] and "absolute path" in problems[4]
    assert "link 'doc/c.md'" in problems[5]
