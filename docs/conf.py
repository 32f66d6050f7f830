"""Sphinx configuration of the maglev_mj documentation.

Build (the gallery's examples are executed; they need the compiled loop, about a minute the
first time):  ``pip install -e ".[docs]" && sphinx-build -W -b html docs docs/_build/html``.
Without running the examples (what ``tests/test_docs.py`` does):  ``-D plot_gallery=0``.
"""

import logging
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's package, installed or not
os.environ.setdefault("MPLBACKEND", "Agg")
# furo's a11y_pygments sets the root logger to INFO on import, and MuJoCo's EGL backend (chosen
# when there is no display: maglev_mj/__init__.py) imports PyOpenGL, which then logs a line per build
logging.getLogger("OpenGL").setLevel(logging.WARNING)

import maglev_mj  # noqa: E402

# `python -m maglev_mj` runs the command line when its module is imported, and autosummary imports
# every submodule while it lists a package's: an empty module stands in for that entry point
import types  # noqa: E402

sys.modules.setdefault("maglev_mj.__main__", types.ModuleType("maglev_mj.__main__"))

project = "maglev_mj"
author = "the maglev_mj authors"
copyright = "maglev_mj authors, MIT licence"
release = maglev_mj.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
templates_path = ["_templates"]

# MyST: plain Markdown pages (the guide pages other contributors add need no Sphinx roles).
# heading anchors give [text](page.md#a-section) links; "myst.header" (a page that starts at ##
# or skips a level) is a style matter, not a broken reference, and so is a code block whose
# language pygments cannot lex: neither fails the -W build. A link to a missing page still does.
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence", "deflist"]
# "ref.python" (not nitpicky, so never a missing target): a short name in a docstring's types that two
# modules define (`Params`, `DriveLayout`) resolves to one of them, as a reader would
suppress_warnings = ["myst.header", "misc.highlighting_failure", "ref.python"]

# the theme
html_theme = "furo"
html_title = f"maglev_mj {release}"
html_static_path = ["_static"]
html_css_files = ["custom.css"]

# API reference: autosummary writes one page per public module (docs/api/index.rst) into
# api/generated/; a page left there by a module since renamed or removed would be read again and
# fail the build, so it is removed first
import importlib.util  # noqa: E402


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def _stale(stub: Path) -> bool:
    """A generated page of a module that is gone, or of a package listing one that is."""
    names = [line.strip() for line in stub.read_text().splitlines()
             if line.startswith("   ") and line.strip().replace(".", "").replace("_", "").isalnum()]
    listed = [n if n.startswith("maglev_mj") else f"{stub.stem}.{n}" for n in names]
    return not all(_module_exists(name) for name in [stub.stem, *listed])


for _stub in (Path(__file__).resolve().parent / "api" / "generated").glob("*.rst"):
    if _stale(_stub):
        _stub.unlink()
autosummary_generate = True
autosummary_imported_members = False
# a module's page documents what it defines (not what its __init__ re-exports: that is documented
# once, where it is defined, and a second description would make every reference ambiguous)
autodoc_default_options = {"members": True, "show-inheritance": True, "member-order": "bysource",
                           "ignore-module-all": True}
autodoc_typehints = "description"
autodoc_mock_imports = []
napoleon_google_docstring = True
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # an "Attributes" section as fields: no second description of a documented member

# the example gallery (sphinx-gallery): every examples/gallery/plot_*.py is run and its figures shown
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "show_memory": False,
    "line_numbers": False,
    "reference_url": {"maglev_mj": None},
    "capture_repr": (),
}

# docstrings are written as plain, unit-carrying prose with a few reST roles; one that would not
# parse as reST (a stray '*', an indented continuation) is shown verbatim instead of warning, so
# a docstring never breaks the -W build -- a broken cross-reference in the pages still does.
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _ext.docstrings import setup as _docstrings_setup  # noqa: E402
from _ext.parameters import setup as _parameters_setup  # noqa: E402


def setup(app):
    _docstrings_setup(app)
    _parameters_setup(app)
