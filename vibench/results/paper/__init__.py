"""The paper beside vibench: its published values (``published.yaml``, read and checked by
:mod:`.published`), its tables laid out with the measured values (:mod:`.tables`), which runs
were trained the paper's way (:mod:`.setup`) and the captions that say what a cell holds
(:mod:`.captions`). numpy and pandas only; never torch."""
