"""Sphinx configuration of the stewart-uq documentation site.

Build it (from the repository root) with ``scripts/build_docs.sh``, or
``pip install ".[docs]" && sphinx-build -W --keep-going -b html docs docs/_build/html``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the build is headless; the library itself never selects a backend

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# document the sources next to this file (also when another copy of the package is installed)
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(HERE))  # gallery_figures (the figure scraper)

import stewart_uq  # noqa: E402

project = "stewart-uq"
author = "stewart-uq developers"
copyright = "stewart-uq developers"
release = stewart_uq.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
templates_path = ["_templates"]
html_static_path = ["_static"]

# ---------------------------------------------------------------------------------------------- MyST
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# ---------------------------------------------------------------------------------------------- API
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"  # the numpydoc "Parameters" sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()
add_module_names = False

# no intersphinx: the build must pass offline (CI), and -W turns an unreachable inventory into an error

# numpydoc renders a "References" section as citations; a module docstring that lists references without
# citing them in its text ("[1]_") is still a useful reference list, so this one check is off
suppress_warnings = ["ref.citation"]

# ---------------------------------------------------------------------------------------------- gallery
# the scraper is named by its import path (a function object here would make the configuration
# unpicklable, which Sphinx warns about)
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"quickstart\.py",
    "image_scrapers": ("gallery_figures.figure_scraper",),
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "show_memory": False,
}

# ---------------------------------------------------------------------------------------------- HTML
html_theme = "pydata_sphinx_theme"
html_title = f"stewart-uq {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_sidebars = {"**": ["sidebar-nav-bs"]}
html_show_sourcelink = False

os.environ.setdefault("MPLBACKEND", "Agg")
