"""cable_calibrations: a patient's tau_m calibrations on the cable robot

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13
"""
from alembic import op
import sqlalchemy as sa


revision = '0003'
down_revision = '0002'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        'cable_calibrations',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('patient_id', sa.Integer(), nullable=False),
        sa.Column('created_by', sa.Integer(), nullable=False),
        sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
        sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
        sa.Column('device_id', sa.String(length=64), nullable=False),
        sa.Column('session_id', sa.String(length=36), nullable=True),
        sa.Column('status', sa.String(length=16), nullable=False),
        sa.Column('error', sa.String(length=500), nullable=True),
        sa.Column('relax', sa.JSON(), nullable=True),
        sa.Column('fit', sa.JSON(), nullable=True),
        sa.Column('result', sa.JSON(), nullable=True),
        sa.ForeignKeyConstraint(['patient_id'], ['patients.id']),
        sa.ForeignKeyConstraint(['created_by'], ['users.id']),
        sa.PrimaryKeyConstraint('id'),
    )
    op.create_index('ix_cable_calibrations_patient_id', 'cable_calibrations', ['patient_id'])
    op.create_index('ix_cable_calibrations_created_at', 'cable_calibrations', ['created_at'])


def downgrade() -> None:
    op.drop_index('ix_cable_calibrations_created_at', table_name='cable_calibrations')
    op.drop_index('ix_cable_calibrations_patient_id', table_name='cable_calibrations')
    op.drop_table('cable_calibrations')
