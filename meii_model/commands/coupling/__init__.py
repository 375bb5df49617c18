"""The exoskeleton worn by a person: the MAHI Exo-II joined to an OpenSim or a MuJoCo arm.

Data flow: :mod:`.human` reads an OpenSim human model (or :mod:`.arm` writes the embedded
arm), :mod:`.human_mjcf` a MuJoCo one, both finding the arm in the joint graph with
:mod:`.recognise` and measuring it at the reference pose; :mod:`.fit` chooses the exo's
passive settings so that the exo's axes meet the arm's; :mod:`.assemble` writes the coupled
``.osim`` from the human's file and the exo's own ``.osim`` writer, joined by cuff bushings,
:mod:`.assemble_mjcf` the coupled MJCF from the human's file and the exo's MJCF writer, joined
by cuff springs; :mod:`.couple` runs it all into one output folder with the report;
:mod:`.picture` draws it. Decisions: docs/coupling.md.

May import every stage (``errors`` .. ``validate``); only ``commands`` import it.
"""
