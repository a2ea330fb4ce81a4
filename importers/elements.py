"""Van der Waals radii (Angstrom) of common elements: Bondi, J. Phys. Chem. 68 (1964) 441,
with Rowland & Taylor (1996) for H; used when particles name chemical elements."""

VDW_RADII = {
    "H": 1.10, "He": 1.40, "Li": 1.82, "C": 1.70, "N": 1.55, "O": 1.52, "F": 1.47, "Ne": 1.54,
    "Na": 2.27, "Mg": 1.73, "Si": 2.10, "P": 1.80, "S": 1.80, "Cl": 1.75, "Ar": 1.88, "K": 2.75,
    "Ni": 1.63, "Cu": 1.40, "Zn": 1.39, "Ga": 1.87, "As": 1.85, "Se": 1.90, "Br": 1.85, "Kr": 2.02,
    "Pd": 1.63, "Ag": 1.72, "Cd": 1.58, "In": 1.93, "Sn": 2.17, "Te": 2.06, "I": 1.98, "Xe": 2.16,
    "Pt": 1.72, "Au": 1.66, "Hg": 1.55, "Tl": 1.96, "Pb": 2.02, "U": 1.86,
}  # fmt: skip


def element_radius(name: str):
    """The radius for a species name that is a chemical element ('Ar', 'AR', 'ar'), else None."""
    key = name.strip().capitalize()
    return VDW_RADII.get(key)


# CPK colours as Jmol draws them (sRGB hex), the colours chemists expect for elements
JMOL_COLORS = {
    "H": "ffffff", "He": "d9ffff", "Li": "cc80ff", "Be": "c2ff00", "B": "ffb5b5", "C": "909090", "N": "3050f8",
    "O": "ff0d0d", "F": "90e050", "Ne": "b3e3f5", "Na": "ab5cf2", "Mg": "8aff00", "Al": "bfa6a6", "Si": "f0c8a0",
    "P": "ff8000", "S": "ffff30", "Cl": "1ff01f", "Ar": "80d1e3", "K": "8f40d4", "Ca": "3dff00", "Ti": "bfc2c7",
    "Cr": "8a99c7", "Mn": "9c7ac7", "Fe": "e06633", "Co": "f090a0", "Ni": "50d050", "Cu": "c88033", "Zn": "7d80b0",
    "Ga": "c28f8f", "Ge": "668f8f", "As": "bd80e3", "Se": "ffa100", "Br": "a62929", "Kr": "5cb8d1", "Rb": "702eb0",
    "Sr": "00ff00", "Pd": "006985", "Ag": "c0c0c0", "Cd": "ffd98f", "In": "a67573", "Sn": "668080", "Te": "d47a00",
    "I": "940094", "Xe": "429eb0", "Cs": "57178f", "Ba": "00c900", "Pt": "d0d0e0", "Au": "ffd123", "Hg": "b8b8d0",
    "Tl": "a6544d", "Pb": "575961", "U": "008fff",
}  # fmt: skip


def element_color(name: str):
    """The Jmol CPK colour (sRGB floats 0..1) of a species name that is an element, else None."""
    h = JMOL_COLORS.get(name.strip().capitalize())
    return None if h is None else tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
