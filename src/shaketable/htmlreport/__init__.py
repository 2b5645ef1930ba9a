"""Self-contained HTML reports: the paper study's (:func:`write_paper_report`) and a campaign's (:func:`write_campaign_report`).

Three parts: :mod:`.document` (:class:`HtmlDocument`, the page both reports
are built with: headings, paragraphs, lists, sortable tables and embedded
PNG figures, one offline file), :mod:`.paper` (the study's report) and
:mod:`.campaign` (a campaign's, its input checked). The reports render what
the study or the campaign computed; their figures are drawn by
:mod:`shaketable.figures`.
"""

from ..errors import ReportError
from .campaign import CRITERION_OPS, MAX_RUN_ROWS, RUN_COLUMNS, RUN_STATUSES, SENSITIVITY_COLUMNS, write_campaign_report
from .document import HtmlDocument
from .paper import write_paper_report

__all__ = ["CRITERION_OPS", "MAX_RUN_ROWS", "RUN_COLUMNS", "RUN_STATUSES", "SENSITIVITY_COLUMNS", "HtmlDocument",
           "ReportError", "write_campaign_report", "write_paper_report"]
