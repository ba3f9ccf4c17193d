// MathJax settings for pymdownx.arithmatex in generic mode: it wraps $...$ as \( \) and $$...$$ as
// \[ \] inside elements of class "arithmatex", and only those are typeset.
window.MathJax = {
  tex: { inlineMath: [["\\(", "\\)"]], displayMath: [["\\[", "\\]"]], processEscapes: true },
  options: { ignoreHtmlClass: ".*", processHtmlClass: "arithmatex" }
};
