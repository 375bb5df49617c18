"""The exoskeleton worn by a person: the MAHI Exo-II joined to an OpenSim arm.

Data flow: :mod:`.human` reads a human model (or :mod:`.arm` writes the embedded arm) and
measures its arm at the reference pose; :mod:`.fit` chooses the exo's passive settings so that
the exo's axes meet the arm's; :mod:`.assemble` writes the coupled ``.osim`` from the human's
file and the exo's own ``.osim`` writer, joined by cuff bushings; :mod:`.couple` runs it all
into one output folder with the report. Decisions: docs/coupling.md.

May import every stage (``errors`` .. ``validate``); only ``commands`` import it.
"""
