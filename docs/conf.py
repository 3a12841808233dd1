"""Sphinx configuration of the ii_manip documentation site (``make docs``).

The site documents the public API only: the names of ``ii_manip.__all__`` and the ``ii-manip``
command line. Two checks run at build time and fail a ``-W`` build: every name of
``ii_manip.__all__`` must have an entry in the API reference, and every subcommand of
``ii-manip`` gets its ``--help`` text on the command-line page (written here, before reading).
"""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import ii_manip
from sphinx.util import logging

HERE = Path(__file__).resolve().parent
GENERATED = HERE / "generated"

project = "ii_manip"
author = "The ii_manip developers"
copyright = "The ii_manip developers"  # noqa: A001 - Sphinx's name
version = release = ii_manip.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# generated/ holds text that pages include (the command line's help), not pages of its own.
exclude_patterns = ["_build", "generated"]

# MyST: $...$ and $$...$$ math (the README's and the docs' equations), and heading anchors so
# that links such as ``failure_modes.md#errors-are-not-statuses`` resolve.
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

# A reference that does not resolve is a warning, so an error under make docs. The docstrings
# also name a few objects that are not public (not in ii_manip.__all__, so not on this site);
# only those are let through. Names of the standard library and of scipy are written as
# literals: the build runs offline, without intersphinx.
nitpicky = True
nitpick_ignore = [
    ("py:class", "Distribution"),
    ("py:class", "SweepConfigError"),
    ("py:data", "NORMAL_REACH"),
    ("py:data", "OUTPUT_FIELDS"),
    ("py:data", "ii_manip.controllers.REGISTRY"),
    ("py:func", "distribution_from_dict"),
    ("py:func", "format_summary"),
]

# autodoc + numpydoc: signatures from the code, sections from the numpy-style docstrings.
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"
autodoc_preserve_defaults = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = f"ii_manip {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_static_path: list[str] = []
html_show_sourcelink = False

# sphinx-gallery: every examples/plot_*.py is executed and its figures kept; a failing example
# fails the build.
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "min_reported_time": 0,
    "matplotlib_animations": False,
    "show_memory": False,
    "capture_repr": ("_repr_html_", "__repr__"),
    "write_computation_times": True,
}


# ---------------------------------------------------------------------------------------------
# The command-line page: ``ii-manip --help`` and every subcommand's, as the installed package
# prints them (``python -m ii_manip`` is the same program as the ``ii-manip`` script).


def _help(*args: str) -> str:
    env = {**os.environ, "COLUMNS": "96", "NO_COLOR": "1"}
    out = subprocess.run(
        [sys.executable, "-m", "ii_manip", *args, "--help"],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    return out.stdout.replace("usage: __main__.py", "usage: ii-manip")


def _subcommands(top: str) -> list[str]:
    """The command names listed under ``COMMAND`` in ``ii-manip --help``."""
    block = top.split("positional arguments:", 1)[-1].split("\n\n", 1)[0]
    names = re.findall(r"^ {4}([a-z][a-z0-9_-]*)(?: |$)", block, flags=re.MULTILINE)
    if not names:
        raise RuntimeError("docs/conf.py: no commands found in `ii-manip --help`")
    return names


def write_cli_page() -> None:
    top = _help()
    parts = ["", "## `ii-manip`", "", "```text", top.rstrip(), "```", ""]
    for name in _subcommands(top):
        parts += [f"## `ii-manip {name}`", "", "```text", _help(name).rstrip(), "```", ""]
    GENERATED.mkdir(exist_ok=True)
    target = GENERATED / "cli_help.md"
    text = "\n".join(parts)
    if not target.exists() or target.read_text() != text:
        target.write_text(text)


# ---------------------------------------------------------------------------------------------
# The README's sections as pages of the user guide (one source: the pages include them). Its
# links are relative to the repository root, and its sections are level-2 headings; as the
# README is read for an include, its links are turned into this site's and each section
# becomes a level-1 heading preceded by a marker, ``<!-- section: TITLE -->``, that the pages
# include from (``:start-after:``) and up to (``:end-before:``).

README_LINKS = {
    "](docs/": "](",  # the docs' pages and figures are this site's, beside the guide pages
    "](benches/RESULTS.md)": "](benchmark_results.md)",
    "](#installing)": "](getting_started.md#installing)",
}


def readme_for_site(app, relative_path, parent_docname, content) -> None:
    if Path(relative_path).as_posix() != "../README.md":
        return
    text = content[0]
    for old, new in README_LINKS.items():
        text = text.replace(old, new)
    text = re.sub(r"^## (.+)$", r"<!-- section: \1 -->\n# \1", text, flags=re.MULTILINE)
    content[0] = re.sub(r"^###", "##", text, flags=re.MULTILINE)


# ---------------------------------------------------------------------------------------------
# Every public name has an entry in the API reference.

logger = logging.getLogger("ii_manip.docs")


def check_public_names(app, env) -> None:
    objects = env.get_domain("py").objects
    missing = [name for name in ii_manip.__all__ if f"ii_manip.{name}" not in objects]
    for name in missing:
        logger.warning(
            "ii_manip.%s is in ii_manip.__all__ but has no entry in the API reference "
            "(add it to a page under docs/api/)",
            name,
        )


def check_gallery_figures(app, env) -> None:
    """Every example made at least one figure (when the gallery ran: not under plot_gallery=0)."""
    if not app.config.sphinx_gallery_conf.get("plot_gallery"):
        return
    images = HERE / "auto_examples" / "images"
    for script in sorted((HERE / ".." / "examples").glob("plot_*.py")):
        if not list(images.glob(f"sphx_glr_{script.stem}_[0-9][0-9][0-9].png")):
            logger.warning("examples/%s made no figure", script.name)


def drop_type_docstrings(app, what, name, obj, options, lines) -> None:
    """A constant (``CONTROLLERS``, ``METRICS``, ...) has no docstring of its own; autodoc would
    show its type's (``tuple``'s). The API pages describe each constant beside its entry."""
    if what == "data" and not isinstance(obj, type):
        own = inspect.cleandoc(type(obj).__doc__ or "")
        if own and "\n".join(lines).strip() == own.strip():
            lines.clear()


def setup(app) -> None:
    write_cli_page()
    app.connect("include-read", readme_for_site)
    # Before numpydoc (priority 500) rewrites the lines.
    app.connect("autodoc-process-docstring", drop_type_docstrings, priority=100)
    app.connect("env-check-consistency", check_public_names)
    app.connect("env-check-consistency", check_gallery_figures)
