"""The cell interface's constants, read from the IDL (idl/tau.idl), the one place they are
defined: the controller checks its values against the same constants (static_assert), so the
tools never retype them.

    import contract
    contract.CONST["FAULT_BUS"]          # 0xFF000000
    contract.decode_fault(code)          # (node or None, cause name)
"""
import os
import re

IDL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "idl", "tau.idl")

_CONST = re.compile(r"^\s*const\s+(?:unsigned\s+)?(?:long|short)\s+(?:long\s+)?([A-Z0-9_]+)\s*="
                    r"\s*(0[xX][0-9A-Fa-f]+|\d+)\s*;", re.M)


def read_constants(path=IDL):
    """Every integer constant of the IDL, by name."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    found = {name: int(value, 0) for name, value in _CONST.findall(text)}
    if not found:
        raise RuntimeError(f"{path}: no integer constants found (is it the cell interface IDL?)")
    return found


CONST = read_constants()


_LAYOUT = {"FAULT_NODE_SHIFT", "FAULT_CAUSE_SHIFT", "FAULT_EMCY_MASK"}


def _names(prefix):
    """{value: 'name'} for the constants PREFIX*, named by the rest in lower case with dashes."""
    return {v: k[len(prefix):].lower().replace("_", "-") for k, v in CONST.items()
            if k.startswith(prefix) and k not in _LAYOUT}


FAULT_CAUSES = _names("FAULT_CAUSE_")  # {3: "silent", ...}
LOOP_FAULTS = _names("FAULT_LOOP_")    # {0xF0000003: "feedback-lost", ...}
MODES = _names("MODE_")
EVENTS = _names("EVENT_")


def decode_fault(code):
    """(node-ID or None, cause) of a fault code as the controller publishes it."""
    if code in LOOP_FAULTS:
        return None, LOOP_FAULTS[code]
    if code == CONST["FAULT_BUS"]:
        return None, "bus"
    cause = (code >> CONST["FAULT_CAUSE_SHIFT"]) & 0xFF
    return code >> CONST["FAULT_NODE_SHIFT"], FAULT_CAUSES.get(cause, f"bit{cause}")
