"""Loopback emulators of the cell's devices, speaking the real wire formats (127.0.0.1 only).

Each emulator runs in background threads, exposes what the device "did" (targets applied,
packets answered) for tests, and injects faults on request with ``inject(kind, duration)``.
"""
