"""Board entry point: copy this file to the board's root as ``main.py`` (see README.md).

MicroPython runs ``main.py`` at boot. Importing it elsewhere does nothing.
"""

if __name__ == "__main__":
    from firmware_proto.board import run

    run()
