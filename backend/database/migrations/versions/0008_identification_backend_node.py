"""identifications.backend_node: which backend node runs (ran) the identification

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-21

Several backends share one database (issue 15). At start-up a backend marks its
own identifications that were still running as failed, and only its own: a
device run or a fit that another backend runs is not interrupted. Null for rows
from before (one backend per database then: they are the starting backend's).
"""
from alembic import op
import sqlalchemy as sa


revision = '0008'
down_revision = '0007'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('identifications', schema=None) as batch_op:
        batch_op.add_column(sa.Column('backend_node', sa.String(length=64), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('identifications', schema=None) as batch_op:
        batch_op.drop_column('backend_node')
