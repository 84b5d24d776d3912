"""pneucascade: GPC / H-infinity cascade position control for electropneumatic cylinders.

Stages (each a sub-package, in its own top-level folder of the repository):

* ``pneucascade.model``      -- symbolic CasADi model of valve, chambers, mechanics; the
  feedback-linearization law (model/).
* ``pneucascade.synthesis``  -- LMI regions, H-infinity synthesis, cascade model and GPC (synthesis/).
* ``pneucascade.codegen``    -- static C from CasADi and jinja2 templates (codegen/).
* ``pneucascade.cosim``      -- nonlinear testbed co-simulating the generated C (cosim/).

Stages hand each other frozen dataclasses; none reaches into another's internals.
"""

__version__ = "0.1.0"
