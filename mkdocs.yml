site_name: cpet
site_description: Constrained optimal control by control parameterization with time scaling, verified between the grid points
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - tools/griffe_cpet.py:NotesAfterParameters
            show_root_heading: true
            show_source: false
            members_order: source
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true
            filters: ["!^_"]
not_in_nav: |
  strategies_p100.md
nav:
  - Home: index.md
  - User guide:
      - Stating a problem: guide/problem.md
      - Time scaling: guide/time-scaling.md
      - The start pipeline: guide/starts.md
      - Strategies for continuous constraints: guide/strategies.md
      - Single and multiple shooting: guide/shooting.md
      - Reading the result and its certificate: guide/certificate.md
      - Discrete-time problems: guide/discrete.md
      - Maxmin problems: guide/maxmin.md
      - PID tuning: guide/pid.md
      - Sweeps on Dask: guide/sweeps.md
      - Feedback around the optimum: guide/feedback.md
  - API reference:
      - cpet: api/cpet.md
      - cpet.batch: api/batch.md
      - cpet.discrete: api/discrete.md
      - cpet.families: api/families.md
      - cpet.feedback: api/feedback.md
      - cpet.maxmin: api/maxmin.md
      - cpet.nlp: api/nlp.md
      - cpet.plot: api/plot.md
      - cpet.shooting: api/shooting.md
      - cpet.strategies: api/strategies.md
      - cpet.zoo: api/zoo.md
  - Results:
      - Reproduction of the thesis: reproduction.md
      - The problem zoo: zoo.md
      - Strategy comparison: strategies.md
      - Performance: performance.md
      - Studies on Dask: studies.md
      - Maxmin studies: maxmin.md
      - Feedback study: feedback.md
  - Contributing:
      - Architecture: architecture.md
