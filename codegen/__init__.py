"""codegen stage: static, embeddable C for the cascade controller.

Modules, one per idea: ``spec`` (the numbers the C embeds, as plain data), ``casadi_law`` (the
feedback-linearization law through CasADi's CodeGenerator), ``render`` (the jinja2 environment
and its number filter), ``generate`` (spec -> templates -> compile check -> atomic write),
``build`` (the one compiler wrapper: host, strict and Cortex-M4F builds, qemu, the cached
libraries), ``cache`` (the one cache of rendered code and built libraries), ``ctypes_binding``
(NAME_init / reset / step from Python) and ``reference`` (the float64 Python reference of
NAME_step). The test and benchmark machinery (recorded replays, the config -> generated-folder
harness, the replay and benchmark mains) is not shipped: it lives in tests/support/.
See docs/firmware.md.
"""
