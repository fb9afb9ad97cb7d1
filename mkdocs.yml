# The documentation site: `mkdocs build --strict` (the docs extra; .ci/run builds it).
site_name: qolo-hil
site_description: Torso-controlled standing mobility vehicle controller (Qolo) and its CAN hardware-in-the-loop bench
docs_dir: docs
theme:
  name: mkdocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
# Strict builds fail on every warning: a broken link or anchor, and a page left out
# of the nav. Links to repository files outside docs/ are inline code instead
# (tests/project/test_doc_commands.py checks that those paths exist).
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Design: design.md
  - Using the bench:
      - Running scenarios: running.md
      - Writing a scenario: scenarios.md
      - Rerun: rerun.md
      - Campaigns: campaigns.md
      - Scale: scale.md
      - The figure-8 study: study.md
      - Tools: tools.md
  - Vehicle and drives:
      - Vehicle files: vehicles.md
      - Calibration: calibration.md
      - Drives: drives.md
      - CiA 402: cia402.md
      - Drive simulators: simulators.md
      - The bench on SocketCAN: bench.md
      - The program: program.md
      - Flight recorder and replay: recorder.md
      - Deploying: deploy.md
      - The injection port: inject.md
      - At the ADC's pins: hil-wiring.md
      - Observing from the bus: observing.md
      - Nobody else drives the wheels: security.md
  - Quality:
      - Strict input: strict_input.md
      - Mutation testing: mutation.md
      - Performance: performance.md
      - Memory: memory.md
      - Development: development.md
      - The SocketCAN VM lane: vm_lane.md
