"""identifications.session_ids: the sessions a device run recorded, in order

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-21

Null for uploads and simulated-rig runs (no session records them); a device
run (source "device") lists its identification sessions, one per configuration,
including those of a run that failed half-way.
"""
from alembic import op
import sqlalchemy as sa


revision = '0006'
down_revision = '0005'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('identifications', schema=None) as batch_op:
        batch_op.add_column(sa.Column('session_ids', sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('identifications', schema=None) as batch_op:
        batch_op.drop_column('session_ids')
