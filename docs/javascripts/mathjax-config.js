/* MathJax 3 for the formulas that pymdownx.arithmatex marks (class "arithmatex", \( \) and \[ \]).
 * The script itself (tex-svg-full.js) is copied into the built site by docs_ext/mkdocs_hooks.py,
 * so the pages render their math offline and from file://. SVG output needs no web fonts, and the
 * "full" build carries every TeX extension, so MathJax loads nothing else at run time. */
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
    tags: "none",
  },
  svg: { fontCache: "global" },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
    enableMenu: false,
  },
};
