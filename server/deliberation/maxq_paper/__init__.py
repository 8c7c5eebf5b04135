"""``maxq-paper``: a paper-faithful MAXQ (issue 16, point 3) — the paper's hierarchy,
Navigate's state S(C_1..C_8, D_E, D_xy, L_V/R) read off the map, Table I's rewards."""

from server.deliberation.maxq_paper.agent import PaperMaxQAgent as PaperMaxQAgent
from server.deliberation.maxq_paper.agent import bind as bind
from server.deliberation.maxq_paper.agent import evaluation_agent as evaluation_agent
from server.deliberation.maxq_paper.agent import paper_schedule as paper_schedule
from server.deliberation.maxq_paper.reading import PaperPicker as PaperPicker
from server.deliberation.maxq_paper.tables import PaperTables as PaperTables
