"""sessions.backend_node: which backend node runs (ran) the session

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-21

Several backends share one database (issue 15). At start-up a backend marks
its own sessions that were still live as faulted, and only its own: another
backend's running session is not an orphan. Null for sessions from before
(one backend per database then: they are the starting backend's).
"""
from alembic import op
import sqlalchemy as sa


revision = '0007'
down_revision = '0006'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('sessions', schema=None) as batch_op:
        batch_op.add_column(sa.Column('backend_node', sa.String(length=64), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('sessions', schema=None) as batch_op:
        batch_op.drop_column('backend_node')
