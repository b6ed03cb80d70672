"""Getting a dataset onto disk (``vibench data fetch``, ``vibench data convert``): the registry's
``download:`` sections (:mod:`.sources`), what a fetch would do (:mod:`.plan`), the transfers
(:mod:`.transfers` over :mod:`.download`, with the source of each part in :mod:`.source_record`
and single members of remote zips in :mod:`.remote_zip`), safe unpacking (:mod:`.unpack`), the
fetch's own state folders (:mod:`.state`), the steps of one sequence (:mod:`.steps`), and
converters from published formats (:mod:`.converters`: ROS bags).

stdlib only for the network (urllib); no torch.
"""

from vibench.data.fetch.steps import fetch, plan

__all__ = ["fetch", "plan"]
