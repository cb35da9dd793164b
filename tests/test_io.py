"""Atomic writes and the Markdown-section rewrite the experiments use on docs/results.md."""

from flexdisassembly.io import write_markdown_section


def test_markdown_section_is_replaced_in_place_or_appended(tmp_path):
    path = tmp_path / "results.md"
    path.write_text("# Results\n\n## A\n\nold a\n\n## B\n\nkept b\n")
    write_markdown_section(path, "## A", "## A\n\nnew a\n")
    assert path.read_text() == "# Results\n\n## A\n\nnew a\n\n## B\n\nkept b\n"
    write_markdown_section(path, "## C", "## C\n\nc\n")
    assert path.read_text() == "# Results\n\n## A\n\nnew a\n\n## B\n\nkept b\n\n## C\n\nc\n"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary file, nothing left behind
