"""What more than one test package (and the benchmarks) share: fakes, head files, the simulator
harnesses, the service harness, the MicroPython runner, the layer parser.

Tests and benchmarks import another package's helpers from here only, never from its test
modules; and the hardware-layer tests (``tests/controller``, ``tests/sim``) reach the app
layer's simulator start-up through :mod:`tests.harness.sim`, the one place that names it.
"""
