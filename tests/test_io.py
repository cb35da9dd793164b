"""Atomic writes and the Markdown-section rewrite the experiments use on docs/results.md."""

import pytest

from flexdisassembly.io import write_markdown_section, write_marked_block


def test_markdown_section_is_replaced_in_place_or_appended(tmp_path):
    path = tmp_path / "results.md"
    path.write_text("# Results\n\n## A\n\nold a\n\n## B\n\nkept b\n")
    write_markdown_section(path, "## A", "## A\n\nnew a\n")
    assert path.read_text() == "# Results\n\n## A\n\nnew a\n\n## B\n\nkept b\n"
    write_markdown_section(path, "## C", "## C\n\nc\n")
    assert path.read_text() == "# Results\n\n## A\n\nnew a\n\n## B\n\nkept b\n\n## C\n\nc\n"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary file, nothing left behind


def test_write_marked_block_replaces_only_between_the_markers(tmp_path):
    path = tmp_path / "doc.md"
    path.write_text("# Doc\n\nbefore\n<!-- x:begin -->\nold\n<!-- x:end -->\nafter\n")
    write_marked_block(path, "<!-- x:begin -->", "<!-- x:end -->", "<!-- x:begin -->\nnew\n<!-- x:end -->")
    assert path.read_text() == "# Doc\n\nbefore\n<!-- x:begin -->\nnew\n<!-- x:end -->\nafter\n"
    fresh = tmp_path / "fresh.md"
    write_marked_block(fresh, "<b>", "<e>", "<b>1<e>", new_file="# T\n<b><e>\n")
    assert fresh.read_text() == "# T\n<b>1<e>\n"
    with pytest.raises(ValueError, match="has no <b> ... <e> markers"):
        write_marked_block(path, "<b>", "<e>", "<b>1<e>")
    with pytest.raises(ValueError, match="does not exist"):
        write_marked_block(tmp_path / "missing.md", "<b>", "<e>", "<b>1<e>")
