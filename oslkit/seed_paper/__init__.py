"""The seed paper, as data for oslkit's general reproduction machinery (:mod:`oslkit.reproduce`,
:mod:`oslkit.report`): its published Tables 2-6 (``paper_tables.yaml``, a copy of the project's
shared data file, value for value) and what the report needs beside them (``reproduction.yaml``:
the tables' headings, which tables share a setup, the paper's claims). Its rows are the row
configs of oslkit's own ``row`` config group (``conf/row/<id>.yaml``: ``+row=t4_moth``), with
the pace its simulation tables imply (``conf/row/pace/paper.yaml``: ``+row/pace=paper``).

Nothing in the machinery knows this paper but as ``reproduce``'s default: a second paper is a
folder or package of the same three things (docs/reproduce.md, "Adding a paper";
docs/design-notes.md says why this one is not a plugin of its own).
"""

#: this paper, as its rows name it (``row.paper``) and ``reproduce`` loads it
PAPER = "pkg://oslkit.seed_paper"
