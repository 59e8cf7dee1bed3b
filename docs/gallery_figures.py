"""sphinx-gallery image scraper for the pyplot-free figures of stewart_uq."""

from __future__ import annotations

from typing import Any


def figure_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any], **kwargs: Any) -> str:
    """Collect the :class:`matplotlib.figure.Figure` objects an example holds in its variables.

    The library's plot functions return pyplot-free figures, which sphinx-gallery's own matplotlib
    scraper (it looks at pyplot's figure manager) does not see.  Each figure is saved once, in the
    code block where it first appears.
    """
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    seen = block_vars.setdefault("stewart_uq_seen_figures", set())
    paths = []
    for value in list(block_vars["example_globals"].values()):
        if isinstance(value, Figure) and id(value) not in seen:
            seen.add(id(value))
            path = next(block_vars["image_path_iterator"])
            value.savefig(path, dpi=110)
            paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
