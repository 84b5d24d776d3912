"""Test and benchmark machinery, kept out of the shipped package (issue 12, item 4).

* ``harness``: config -> model, synthesis and a generated folder in one call (``prepare``).
* ``replay``: recorded closed-loop input sequences and the C main that replays them on the
  host and on qemu (``templates/replay_main.c.j2``).
* ``templates/``: the replay main and the two benchmark mains of benchmarks/bench_codegen.py
  (``bench_main.c.j2``, ``bench_straightforward.c.j2``), rendered with the generator's own
  environment (``pneucascade.codegen.render.render(..., template_dir=TEMPLATES)``).

Import as ``from tests.support import harness, replay`` with the repository on ``sys.path``
(pytest run as ``python -m pytest`` from the repository, or benchmarks/).
"""

from pathlib import Path

TEMPLATES = Path(__file__).resolve().parent / "templates"
