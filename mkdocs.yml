# The documentation site: `pip install '.[docs]' && mkdocs build` writes site/ (open
# site/index.html), `mkdocs serve` serves it while you edit. Built in strict mode: any
# warning (a broken link, a docstring griffe cannot read) fails the build
# (tests/test_docs_site.py builds it in the slow tier).
site_name: bcre-mol
site_description: >-
  Method-of-lines solver (SUNDIALS CVODE and ARKODE) for the BCRE family of granular
  surface-flow models
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false

# files of docs/ that are not pages of the site: the gallery's generator (the gallery
# page is its output), the API reference's griffe extension and the hook below
exclude_docs: |
  /make_gallery.py
  /griffe_rst.py
  /hooks.py

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: light mode

nav:
  - Home: index.md
  - The model: model.md
  - Running and studies: guide.md
  - Tutorials:
      - "The paper's figures and a convergence table": tutorials/line.py
      - A pile on a round table: tutorials/round-table.py
      - A mixture in a silo: tutorials/silo.py
  - The output: output.md
  - Performance: performance.md
  - Config reference: config.md
  - Design: design.md
  - Gallery: gallery.md
  - API reference:
      - api/index.md
      - bcre_mol: api/bcre_mol.md
      - Config: api/config.md
      - Laws: api/laws.md
      - Models: api/models.md
      - Integrators: api/integrators.md
      - Output files: api/io.md
      - Pipeline: api/pipeline.md
      - Plotting: api/plotting.md
      - Studies: api/studies.md
      - Examples and errors: api/examples.md
      - Discretisation: api/discretisation.md
      - Validation: api/validation.md

markdown_extensions:
  - toc:
      permalink: true
      # GitHub's anchors (no collapsing of dashes), so that a link works on both
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
  - tables
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true

# math ($...$, $$...$$; the tutorials' notebooks) is typeset in the browser by MathJax; the
# build itself needs no network
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

# the benchmarks' pictures (benchmarks/*.png, outside docs/) are pages' pictures too
hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      # the tutorials: jupytext notebooks (percent format), executed at build time; an
      # error in a cell fails the build
      include: ["tutorials/*.py"]
      execute: true
      allow_errors: false
      include_source: true
      # executed by every build, against the code as it is (no cache of old outputs)
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # bcre_mol/ links discretisation/ and validation/ in: griffe finds
          # bcre_mol.discretisation and bcre_mol.validation through bcre_mol
          paths: [.]
          options:
            # the docstrings' Sphinx roles and simple tables in their Markdown form
            extensions:
              - docs/griffe_rst.py:RstToMarkdown
            # the docstrings are prose (no Args:/Parameters sections); google is the style
            # griffe reads them by, with no warning
            docstring_style: google
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            # every public member, documented or not (an undocumented method is still API)
            show_if_no_docstring: true
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
