"""phyxel: meshless animation of elastic, plastic and fracturing solids.

Pauly, Keiser, Adams, Dutré, Gross, Guibas, "Meshless Animation of Fracturing Solids",
SIGGRAPH 2005; built on Müller et al., "Point Based Animation of Elastic, Plastic and
Melting Objects", SCA 2004.
"""

__version__ = "0.1.0"
