# The documentation site: `pip install -c constraints/ci.txt ".[docs]" && mkdocs build --strict --site-dir site`
# (.ci/run builds it). The pages are docs/*.md; the CLI help blocks are generated at build time by
# docs/hooks.py from the installed `higs`, so they cannot drift from the code.
site_name: higs
site_description: Design and verify HIGS controllers for negative-imaginary plants
docs_dir: docs
strict: true
validation:            # with --strict, a link to a missing page or heading fails the build
  links:
    anchors: warn
    unrecognized_links: warn
exclude_docs: |
  *.py

theme:
  name: material
  font: false          # no web fonts: the site works offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks.py

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Reference:
      - Command line: cli.md
      - Plant and controller files: file_formats.md
      - Python API: api.md
      - Exit codes and errors: errors.md
  - Theory:
      - The mathematics: theory.md
      - How certify decides: ni_certification.md
      - The loop certificate: loop_certificate.md
      - Loop certificate proof: loop_certificate_proof.md
      - Certified synthesis: design.md
      - Fitting measured data: fit.md
      - Plant families: families.md
      - Simulation kernels: kernels.md
      - C code generation: codegen.md
  - Guarantees and limits:
      - Reliability: reliability.md
      - Choices and limits: limits.md
  - Development:
      - Test plan: tests.md
      - Benchmarks: benchmarks.md
      - Layout, dependencies, tooling: development.md

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

extra_javascript:
  - javascripts/mathjax.js
  # MathJax renders the math in the browser; the build itself needs no network.
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            filters: ["!^_"]
            heading_level: 3
