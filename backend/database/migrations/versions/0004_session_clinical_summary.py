"""sessions.clinical_summary: a session's clinical summary, stored when it ends

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-14

Null for sessions that ended before it existed: their summary is computed from
the recording and stored on first read (backend.review.service).
"""
from alembic import op
import sqlalchemy as sa


revision = '0004'
down_revision = '0003'
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table('sessions', schema=None) as batch_op:
        batch_op.add_column(sa.Column('clinical_summary', sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table('sessions', schema=None) as batch_op:
        batch_op.drop_column('clinical_summary')
