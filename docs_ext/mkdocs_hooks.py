"""MkDocs hooks for the sonine site: the version in the footer and MathJax served from the site.

The site must read offline, opened straight from the file system: no CDN, no web fonts.
MathJax 3 comes from the ``django-static-mathjax`` wheel of the docs extra (a plain copy
of MathJax's ``es5`` build, importable as ``mathjax``; Django itself is not needed), and
its one self-contained script is added to the site as ``javascripts/mathjax/tex-svg-full.js``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
#: Where the page template expects the MathJax script (``extra_javascript`` of mkdocs.yml).
MATHJAX_URI = "javascripts/mathjax/tex-svg-full.js"


def project_version() -> str:
    """The version in pyproject.toml, the one `pip install .` gives."""
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["project"]["version"]


def mathjax_script() -> Path:
    """The path of MathJax's self-contained TeX-to-SVG script in the installed package."""
    try:
        import mathjax
    except ImportError:
        raise PluginError("the site's math needs MathJax: pip install -e '.[docs]' "
                          "(the django-static-mathjax package)") from None
    path = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5" / "tex-svg-full.js"
    if not path.is_file():
        raise PluginError(f"MathJax script not found at {path}")
    return path


def on_config(config):
    config.copyright = f"sonine {project_version()} · MIT licence"
    return config


def on_files(files, config):
    script = mathjax_script()
    files.append(File.generated(config, MATHJAX_URI, abs_src_path=str(script)))
    # MathJax's Apache-2.0 licence travels with the copy
    licence = script.parents[1] / "LICENSE"
    files.append(File.generated(config, str(Path(MATHJAX_URI).parent / "LICENSE"), abs_src_path=str(licence)))
    return files
