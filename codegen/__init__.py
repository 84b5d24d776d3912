"""codegen stage: static, embeddable C for the cascade controller.

Modules, one per idea: ``spec`` (the numbers the C embeds, as plain data), ``casadi_law`` (the
feedback-linearization law through CasADi's CodeGenerator), ``render`` (the jinja2 environment
and its number filter), ``generate`` (spec -> templates -> compile check -> atomic write),
``build`` (host, strict and Cortex-M4F builds, qemu), ``ctypes_binding`` (NAME_init / reset /
step from Python), ``reference`` (the float64 Python reference of NAME_step), ``replay``
(recorded input sequences) and ``harness`` (config -> generated folder in one call).
See docs/firmware.md.
"""
